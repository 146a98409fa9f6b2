// Interop: OmniKit logs read by the official TypeScript MCAP libraries (@mcap/core with CRC
// validation, @foxglove/rosmsg2-serialization for the CDR payloads), through
// tests/interop/read_mcap.mjs. Skips where Node.js or its packages are absent, unless
// OMNI_REQUIRE_INTEROP=1 (CI sets it, after scripts/setup installed them).
#include <gtest/gtest.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/formats/log.h"
#include "omni/formats/scene_messages.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::formats {
namespace {

bool Required() {
  const char* v = std::getenv("OMNI_REQUIRE_INTEROP");
  return v != nullptr && std::string(v) == "1";
}

class McapInterop : public ::testing::TestWithParam<Compression> {};

TEST_P(McapInterop, OfficialTypeScriptReaderAgrees) {
  std::string out;
  const bool have_node = testing::RunCommand("node --version", &out) == 0;
  const bool have_modules = testing::PathExists("tests/interop/node_modules/@mcap/core");
  if (!have_node || !have_modules) {
    if (Required()) FAIL() << "OMNI_REQUIRE_INTEROP=1 but node or tests/interop/node_modules is missing (run scripts/setup)";
    GTEST_SKIP() << "Node.js or tests/interop/node_modules missing (scripts/setup installs them)";
  }
  const std::string dir = testing::MakeTempDir();
  const std::string log = dir + "/flight.mcap";
  const Rig rig = testing::ReferenceRig();
  LogWriterOptions o;
  o.mcap.compression = GetParam();
  o.mcap.chunk_size_bytes = 64 * 1024;  // Several chunks.
  auto w = LogWriter::Create(log, rig, o);
  ASSERT_TRUE(w.ok());
  const int64_t t0 = 1'700'000'000'123'456'789;
  int imu = 0, sets = 0, poses = 0;
  for (int64_t i = 0; i < 1000; ++i) {  // 2 s at 500 Hz.
    const int64_t t = t0 + i * 2'000'000;
    if (i % 25 == 0) {
      FrameSet f;
      f.t_ns = t;
      for (int c = 0; c < 4; ++c) f.images.push_back(CameraImage{64, 32, "mono8", 64, std::vector<uint8_t>(2048, static_cast<uint8_t>(i + c))});
      ASSERT_TRUE((*w)->WriteFrameSet(f).ok());
      ++sets;
    }
    ImuSample s;
    s.t_ns = t;
    s.gyro = {0.001 * i, -0.002, 0.003};
    s.accel = {0.125 + i, -0.5, 9.80665};
    ASSERT_TRUE((*w)->WriteImu(s).ok());
    ++imu;
    if (i % 5 == 0) {
      ASSERT_TRUE((*w)->WritePose(kMocapTopic, t, SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.01 * i, 0, 1))).ok());
      ++poses;
    }
  }
  ASSERT_TRUE((*w)->Close().ok());
  // The scene messages: /tf_static once, and /mocap/path re-published by the writer's policy.
  PathBuilder policy("world");
  int paths = 0;
  for (int i = 0; i < poses; ++i) {
    if (policy.Add(t0 + i * 10'000'000LL, SE3())) ++paths, policy.Message();
  }
  paths += policy.Finish();
  nlohmann::json e;
  e["message_count"] = imu + sets * 4 + poses + 1 + paths;
  e["tf_static"] = {"imu -> cam0", "imu -> cam1", "imu -> cam2", "imu -> cam3"};
  const SE3 T_imu_cam0 = rig.cameras[0].T_cam_imu->Inverse();
  e["tf_static_first"] = {T_imu_cam0.translation().x(), T_imu_cam0.translation().y(), T_imu_cam0.translation().z(), T_imu_cam0.so3().x(),
                          T_imu_cam0.so3().y(),         T_imu_cam0.so3().z(),         T_imu_cam0.so3().w()};
  e["last_path_poses"]["/mocap/path"] = poses;
  e["topics"]["/tf_static"] = {{"count", 1}, {"first_ns", std::to_string(t0)}, {"last_ns", std::to_string(t0)}, {"schema", "tf2_msgs/msg/TFMessage"}};
  e["topics"]["/mocap/path"] = {
      {"count", paths}, {"first_ns", std::to_string(t0)}, {"last_ns", std::to_string(t0 + 995 * 2'000'000LL)}, {"schema", "nav_msgs/msg/Path"}};
  for (int c = 0; c < 4; ++c) {
    e["topics"][CameraTopic(c)] = {
        {"count", sets}, {"first_ns", std::to_string(t0)}, {"last_ns", std::to_string(t0 + 975 * 2'000'000LL)}, {"schema", "sensor_msgs/msg/Image"}};
  }
  e["topics"]["/imu0"] = {
      {"count", imu}, {"first_ns", std::to_string(t0)}, {"last_ns", std::to_string(t0 + 999 * 2'000'000LL)}, {"schema", "sensor_msgs/msg/Imu"}};
  e["topics"]["/mocap/pose"] = {
      {"count", poses}, {"first_ns", std::to_string(t0)}, {"last_ns", std::to_string(t0 + 995 * 2'000'000LL)}, {"schema", "geometry_msgs/msg/PoseStamped"}};
  e["imu_first"] = {{"t_ns", std::to_string(t0)}, {"accel", {0.125, -0.5, 9.80665}}};
  e["attachments"] = {"rig/camchain.yaml", "rig/imu.yaml"};
  ASSERT_TRUE(WriteFileAtomically(dir + "/expect.json", e.dump()).ok());
  const int code = testing::RunCommand("node tests/interop/read_mcap.mjs " + log + " " + dir + "/expect.json", &out);
  EXPECT_EQ(code, 0) << out;
  EXPECT_NE(out.find("interop: all checks passed"), std::string::npos) << out;
}

INSTANTIATE_TEST_SUITE_P(Compressions, McapInterop, ::testing::Values(Compression::kNone, Compression::kLz4, Compression::kZstd),
                         [](const auto& info) { return std::string(ToString(info.param)); });

}  // namespace
}  // namespace omni::formats
