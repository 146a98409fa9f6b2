// ROS 1 bags written by ROS's own rosbag library (tests/formats/make_ros1_bags.py, Debian's
// python3-rosbag): the reader's summary and messages against what the script says it wrote, in
// uncompressed, bz2 and lz4 chunks and cut off mid-chunk; `omni import rosbag`'s frame sets, IMU and
// poses read back from the log; trajectories straight from a bag (PoseStamped, Odometry, tf).
// Skips where python3-rosbag is missing, unless OMNI_REQUIRE_INTEROP=1 (CI).
#include "omni/formats/rosbag.h"

#include <gtest/gtest.h>

#include <algorithm>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/evaluation/trajectory_eval.h"
#include "omni/formats/io.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/rosbag_import.h"
#include "test_data.h"

namespace omni::formats {
namespace {

constexpr const char* kCams = R"(cam0:
  camera_model: pinhole
  intrinsics: [50.0, 50.0, 32.0, 24.0]
  distortion_model: radtan
  distortion_coeffs: [0.0, 0.0, 0.0, 0.0]
  resolution: [64, 48]
  T_cam_imu: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  rostopic: /cam0/image_raw
cam1:
  camera_model: pinhole
  intrinsics: [50.0, 50.0, 32.0, 24.0]
  distortion_model: radtan
  distortion_coeffs: [0.0, 0.0, 0.0, 0.0]
  resolution: [64, 48]
  T_cam_imu: [[0, 0, 1, 0.1], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]
  rostopic: /cam1/image_raw
)";

class Ros1Bag : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir());
    const std::string cmd = "/usr/bin/python3 tests/formats/make_ros1_bags.py " + *dir_ + " 2>" + *dir_ + "/py.err";
    ok_ = std::system(cmd.c_str()) == 0;
    if (ok_) {
      std::ifstream f(*dir_ + "/manifest.json");
      manifest_ = new nlohmann::json(nlohmann::json::parse(f));
      ok_ = WriteFileAtomically(*dir_ + "/cams.yaml", kCams).ok();
    }
  }
  void SetUp() override {
    if (ok_) return;
    const char* v = std::getenv("OMNI_REQUIRE_INTEROP");
    if (v && std::string(v) == "1")
      FAIL() << "OMNI_REQUIRE_INTEROP=1 but python3-rosbag could not write the bags (scripts/setup installs it): " << *ReadFileToString(*dir_ + "/py.err");
    GTEST_SKIP() << "python3-rosbag is missing (scripts/setup installs it)";
  }
  static std::string* dir_;
  static nlohmann::json* manifest_;
  static bool ok_;
};
std::string* Ros1Bag::dir_ = nullptr;
nlohmann::json* Ros1Bag::manifest_ = nullptr;
bool Ros1Bag::ok_ = false;

TEST_F(Ros1Bag, ReadsEveryCompressionAsWritten) {
  for (const char* c : {"none", "bz2", "lz4"}) {
    SCOPED_TRACE(c);
    const nlohmann::json& m = (*manifest_)[c];
    const std::string path = *dir_ + "/flight_" + c + ".bag";
    ASSERT_TRUE(IsRos1Bag(path));
    auto bag = Ros1BagReader::Open(path);
    ASSERT_TRUE(bag.ok()) << bag.status().ToString();
    const BagInfo& info = (*bag)->info();
    EXPECT_TRUE(info.indexed);
    EXPECT_EQ(info.chunk_compression.count(c), 1u);
    EXPECT_GT(info.chunks, 5u);  // 8 kB chunks.
    uint64_t total = 0;
    for (const auto& [topic, n] : m["counts"].items()) {
      uint64_t got = 0;
      for (const BagConnection* conn : info.ConnectionsOf(topic)) got += info.message_counts.at(conn->id);
      EXPECT_EQ(got, n.get<uint64_t>()) << topic;
      total += n.get<uint64_t>();
    }
    EXPECT_EQ(info.messages(), total);
    ASSERT_EQ(info.ConnectionsOf("/imu0").size(), 1u);
    EXPECT_EQ(info.ConnectionsOf("/imu0")[0]->type, "sensor_msgs/Imu");
    EXPECT_NE(info.ConnectionsOf("/imu0")[0]->message_definition.find("geometry_msgs/Vector3 angular_velocity"), std::string::npos);
    // The IMU values, in order, exactly as written.
    size_t k = 0;
    ASSERT_TRUE((*bag)
                    ->Read(
                        [&](const BagConnection&, int64_t, std::string_view data) -> Status {
                          OMNI_ASSIGN_OR_RETURN(const ros1::Imu imu, ros1::DecodeImu(data));
                          const auto& want = m["imu"][k++];
                          EXPECT_EQ(imu.sample.t_ns, want[0].get<int64_t>());
                          EXPECT_EQ(imu.sample.gyro.x(), want[1].get<double>());
                          EXPECT_EQ(imu.sample.accel.y(), want[5].get<double>());
                          return Status::Ok();
                        },
                        {"/imu0"})
                    .ok());
    EXPECT_EQ(k, m["imu"].size());
  }
}

TEST_F(Ros1Bag, ACutOffBagIsReadUpToItsLastWholeRecord) {
  auto bag = Ros1BagReader::Open(*dir_ + "/cut.bag");
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  const BagInfo& info = (*bag)->info();
  EXPECT_FALSE(info.indexed);
  EXPECT_GT(info.bytes_lost, 0u);
  EXPECT_FALSE(info.warnings.empty());
  const uint64_t full = (*manifest_)["lz4"]["counts"]["/imu0"].get<uint64_t>();
  uint64_t imu = 0;
  for (const BagConnection* c : info.ConnectionsOf("/imu0")) imu += info.message_counts.at(c->id);
  EXPECT_GT(imu, full / 3);  // 60% of the file: most of the messages...
  EXPECT_LT(imu, full);      // ...but not all, and the summary says so.
  // Damage inside a bag is an error naming the file; an unknown compression names itself.
  std::string bytes = *ReadFileToString(*dir_ + "/flight_lz4.bag");
  const size_t at = bytes.find("compression=lz4");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 15, "compression=xz9");
  ASSERT_TRUE(WriteFileAtomically(*dir_ + "/xz.bag", bytes).ok());
  auto xz = Ros1BagReader::Open(*dir_ + "/xz.bag");
  ASSERT_TRUE(xz.ok());
  Status s = (*xz)->Read([](const BagConnection&, int64_t, std::string_view) { return Status::Ok(); });
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("xz.bag"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("compression 'xz9'"), std::string::npos) << s.message();
  EXPECT_FALSE(Ros1BagReader::Open(*dir_ + "/cams.yaml").ok());
}

TEST_F(Ros1Bag, ImportMakesFrameSetsByStampAndCopiesImuAndPoses) {
  const nlohmann::json& m = (*manifest_)["bz2"];
  RosbagImportOptions o;
  o.bags = {*dir_ + "/flight_bz2.bag"};
  o.calib_path = *dir_ + "/cams.yaml";
  auto sum = ImportRosbag(o, *dir_ + "/imported.mcap");
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  const int frames = m["frames"].get<int>();
  EXPECT_EQ(sum->frame_sets, static_cast<uint64_t>(frames));
  EXPECT_EQ(sum->incomplete_frame_sets, 1u);                       // cam1 misses one frame.
  EXPECT_EQ(sum->camera_topics[1], "/cam1/image_raw/compressed");  // Found from the camchain's /cam1/image_raw.
  EXPECT_NEAR(sum->max_spread_ms, 1.0, 1e-3);                      // The script rounds its float stamps to about 0.1 us.
  EXPECT_EQ(sum->imu_samples, m["imu"].size());
  // Nothing is dropped or changed silently: /tf is named as not imported (with how to evaluate
  // against it), /odom as converted to a PoseStamped, in the summary's text too.
  auto has = [](const std::vector<std::string>& lines, const std::string& what) {
    return std::any_of(lines.begin(), lines.end(), [&](const std::string& l) { return l.find(what) != std::string::npos; });
  };
  EXPECT_TRUE(has(sum->dropped, "/tf (tf2_msgs/TFMessage): tf is not imported")) << sum->ToText();
  EXPECT_TRUE(has(sum->converted, "/odom (nav_msgs/Odometry): written as geometry_msgs/msg/PoseStamped")) << sum->ToText();
  EXPECT_FALSE(has(sum->converted, "/mocap/pose")) << sum->ToText();  // Already a PoseStamped.
  EXPECT_NE(sum->ToText().find("not imported: /tf"), std::string::npos) << sum->ToText();
  auto reader = LogReader::Open(*dir_ + "/imported.mcap");
  ASSERT_TRUE(reader.ok());
  std::vector<FrameSet> sets;
  std::vector<ImuSample> imu;
  std::vector<StampedPose> poses;
  LogReader::Callbacks cb;
  cb.on_frame_set = [&](const FrameSet& s) {
    sets.push_back(s);
    return Status::Ok();
  };
  cb.on_imu = [&](const ImuSample& s) {
    imu.push_back(s);
    return Status::Ok();
  };
  cb.on_pose = [&](const std::string& topic, const StampedPose& p) {
    if (topic == "/mocap/pose") poses.push_back(p);
    return Status::Ok();
  };
  ASSERT_TRUE((*reader)->Read(cb).ok());
  ASSERT_EQ(sets.size(), static_cast<size_t>(frames));
  const int missing = m["missing"].get<int>();
  for (int k = 0; k < frames; ++k) {
    ASSERT_EQ(sets[k].images.size(), 2u);
    EXPECT_EQ(sets[k].images[1].has_value(), k != missing) << k;
    for (int cam = 0; cam < 2; ++cam) {
      if (!sets[k].images[cam]) continue;
      const CameraImage& img = *sets[k].images[cam];
      ASSERT_EQ(img.encoding, "mono8");
      for (int y = 0; y < 48; y += 7) {
        for (int x = 0; x < 64; x += 5) {
          // The script's pattern, through raw Image (cam0) and PNG CompressedImage (cam1): lossless.
          ASSERT_EQ(img.data[y * img.step + x], (x * 3 + y * 5 + k * 7 + cam * 11) % 256) << k << " " << cam;
        }
      }
    }
  }
  ASSERT_EQ(imu.size(), m["imu"].size());
  // In time order although the bag records motion capture 30 ms after the images: the file itself
  // (as a streaming reader sees it) and what the reader delivers.
  {
    auto src = FileSource::Open(*dir_ + "/imported.mcap");
    ASSERT_TRUE(src.ok());
    uint64_t last = 0, messages = 0;
    ASSERT_TRUE(ReadMcapStream(**src, McapStreamOptions{}, [&](const mcap::Record& r, const McapRecordPosition&) {
                  if (const auto* msg = std::get_if<mcap::Message>(&r)) {
                    EXPECT_GE(msg->log_time, last) << "message " << messages;
                    last = msg->log_time;
                    ++messages;
                  }
                  return Status::Ok();
                }).ok());
    EXPECT_GT(messages, 300u);
  }
  for (size_t i = 1; i < imu.size(); ++i) ASSERT_GT(imu[i].t_ns, imu[i - 1].t_ns) << i;
  for (size_t i = 1; i < poses.size(); ++i) ASSERT_GT(poses[i].t_ns, poses[i - 1].t_ns) << i;
  EXPECT_EQ(imu[10].t_ns, m["imu"][10][0].get<int64_t>());
  EXPECT_EQ(imu[10].gyro.x(), m["imu"][10][1].get<double>());
  ASSERT_EQ(poses.size(), m["poses"].size());
  EXPECT_EQ(poses[3].pose.translation().x(), m["poses"][3][1].get<double>());
  // Bad input: a camchain whose cameras the bag does not have, an IMU topic that is not there.
  RosbagImportOptions bad = o;
  bad.camera_topics = {"/cam0/image_raw", "/cam9/image_raw"};
  auto nocam = ImportRosbag(bad, *dir_ + "/bad.mcap");
  ASSERT_FALSE(nocam.ok());
  EXPECT_NE(nocam.status().message().find("cam1: topic '/cam9/image_raw' is not in"), std::string::npos) << nocam.status().message();
  EXPECT_NE(nocam.status().message().find("/cam1/image_raw/compressed (sensor_msgs/CompressedImage)"), std::string::npos);
  bad.camera_topics = {"/cam0/image_raw"};
  EXPECT_FALSE(ImportRosbag(bad, *dir_ + "/bad.mcap").ok());  // One topic for two cameras.
  bad = o;
  bad.imu_topic = "/imu9";
  auto noimu = ImportRosbag(bad, *dir_ + "/bad.mcap");
  ASSERT_FALSE(noimu.ok());
  EXPECT_NE(noimu.status().message().find("'/imu9'"), std::string::npos);
  EXPECT_FALSE(std::ifstream(*dir_ + "/bad.mcap").good());  // Nothing half-written is left.
  // A cut-off bag imports what it holds and says what was lost.
  o.bags = {*dir_ + "/cut.bag"};
  auto cut = ImportRosbag(o, *dir_ + "/cut.mcap");
  ASSERT_TRUE(cut.ok()) << cut.status().ToString();
  EXPECT_GT(cut->bytes_lost, 0u);
  EXPECT_LT(cut->frame_sets, static_cast<uint64_t>(frames));
  EXPECT_NE(cut->ToText().find("bytes lost"), std::string::npos);
}

TEST_F(Ros1Bag, TrajectoriesStraightFromABag) {
  const std::string bag = *dir_ + "/flight_lz4.bag";
  auto mocap = evaluation::LoadTrajectory(bag, "/mocap/pose");
  ASSERT_TRUE(mocap.ok()) << mocap.status().ToString();
  EXPECT_EQ(mocap->poses.size(), (*manifest_)["lz4"]["poses"].size());
  auto odom = evaluation::LoadTrajectory(bag, "/odom");
  ASSERT_TRUE(odom.ok()) << odom.status().ToString();
  evaluation::TrajectorySource tf{"/tf", "map", "base_link", ""};
  auto fromtf = evaluation::LoadTrajectory(bag, tf);
  ASSERT_TRUE(fromtf.ok()) << fromtf.status().ToString();
  ASSERT_EQ(fromtf->poses.size(), odom->poses.size());  // Two transforms a message; only map -> base_link.
  for (size_t i = 0; i < odom->poses.size(); ++i) {
    EXPECT_EQ(fromtf->poses[i].t_ns, odom->poses[i].t_ns);
    EXPECT_EQ(fromtf->poses[i].pose.translation(), odom->poses[i].pose.translation());
  }
  evaluation::TrajectoryEvalOptions eo;
  eo.alignment = evaluation::Alignment::kNone;
  auto r = evaluation::EvaluateTrajectory(*mocap, *fromtf, eo);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->n, odom->poses.size());
  EXPECT_LT(r->translation.max, 1e-12);
  tf.child_frame = "nothere";
  auto none = evaluation::LoadTrajectory(bag, tf);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("map -> base_link"), std::string::npos) << none.status().message();
  auto notopic = evaluation::LoadTrajectory(bag, "/nothere");
  ASSERT_FALSE(notopic.ok());
  EXPECT_NE(notopic.status().message().find("/mocap/pose (geometry_msgs/PoseStamped)"), std::string::npos);
}

// ROS 2 bags written by the official TypeScript MCAP writer with Foxglove's CDR serializer
// (tests/interop/write_ros2_bag.mjs) and the same messages in rosbag2's sqlite3 layout by Python's
// sqlite3 (write_ros2_db3.py). Needs Node.js and tests/interop/node_modules, as the MCAP interop test.
class Ros2Bag : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir());
    const std::string cmd = "node tests/interop/write_ros2_bag.mjs " + *dir_ + " 2>" + *dir_ + "/js.err && /usr/bin/python3 " +
                            "tests/interop/write_ros2_db3.py " + *dir_ + " 2>>" + *dir_ + "/js.err";
    ok_ = std::system(cmd.c_str()) == 0;
    if (ok_) {
      std::ifstream f(*dir_ + "/manifest2.json");
      manifest_ = new nlohmann::json(nlohmann::json::parse(f));
      ok_ = WriteFileAtomically(*dir_ + "/cams.yaml", kCams).ok();
    }
  }
  void SetUp() override {
    if (ok_) return;
    const char* v = std::getenv("OMNI_REQUIRE_INTEROP");
    if (v && std::string(v) == "1") FAIL() << "OMNI_REQUIRE_INTEROP=1 but the ROS 2 bags could not be written: " << *ReadFileToString(*dir_ + "/js.err");
    GTEST_SKIP() << "Node.js or tests/interop/node_modules missing (scripts/setup installs them)";
  }
  static std::string* dir_;
  static nlohmann::json* manifest_;
  static bool ok_;
};
std::string* Ros2Bag::dir_ = nullptr;
nlohmann::json* Ros2Bag::manifest_ = nullptr;
bool Ros2Bag::ok_ = false;

TEST_F(Ros2Bag, McapAndSqliteBagsReadAsWritten) {
  for (const std::string name : {"bag_mcap", "bag_db3", "bag_db3/bag_db3_0.db3"}) {
    SCOPED_TRACE(name);
    const std::string path = *dir_ + "/" + name;
    ASSERT_TRUE(IsBag(path));
    auto bag = OpenBag(path);
    ASSERT_TRUE(bag.ok()) << bag.status().ToString();
    const BagInfo& info = (*bag)->info();
    for (const auto& [topic, n] : (*manifest_)["counts"].items()) {
      const auto conns = info.ConnectionsOf(topic);
      ASSERT_EQ(conns.size(), 1u) << topic;
      EXPECT_EQ(info.message_counts.at(conns[0]->id), n.get<uint64_t>()) << topic;
    }
    EXPECT_EQ(info.ConnectionsOf("/imu0")[0]->type, "sensor_msgs/msg/Imu");
    size_t k = 0;
    ASSERT_TRUE((*bag)
                    ->Read(
                        [&](const BagConnection& c, int64_t, std::string_view data) -> Status {
                          OMNI_ASSIGN_OR_RETURN(const ImuSample s, DecodeImuMessage(c.type, data));
                          const auto& want = (*manifest_)["imu"][k++];
                          EXPECT_EQ(s.t_ns, std::stoll(want[0].get<std::string>()));
                          EXPECT_EQ(s.gyro.x(), want[1].get<double>());
                          EXPECT_EQ(s.accel.y(), want[5].get<double>());
                          return Status::Ok();
                        },
                        {"/imu0"})
                    .ok());
    EXPECT_EQ(k, (*manifest_)["imu"].size());
  }
  EXPECT_FALSE(OpenBag(*dir_ + "/nothere").ok());
  ASSERT_TRUE(WriteFileAtomically(*dir_ + "/notabag.db3", "hello").ok());
  auto bad = OpenBag(*dir_ + "/notabag.db3");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("notabag.db3"), std::string::npos) << bad.status().message();
}

TEST_F(Ros2Bag, ImportAndTrajectoriesFromEitherStorage) {
  for (const std::string name : {"bag_mcap", "bag_db3"}) {
    SCOPED_TRACE(name);
    RosbagImportOptions o;
    o.bags = {*dir_ + "/" + name};
    o.calib_path = *dir_ + "/cams.yaml";
    auto sum = ImportRosbag(o, *dir_ + "/" + name + ".mcap");
    ASSERT_TRUE(sum.ok()) << sum.status().ToString();
    const int frames = (*manifest_)["frames"].get<int>();
    EXPECT_EQ(sum->frame_sets, static_cast<uint64_t>(frames));
    EXPECT_EQ(sum->incomplete_frame_sets, 0u);
    EXPECT_EQ(sum->imu_samples, (*manifest_)["imu"].size());
    auto reader = LogReader::Open(*dir_ + "/" + name + ".mcap");
    ASSERT_TRUE(reader.ok());
    int k = 0;
    LogReader::Callbacks cb;
    cb.on_frame_set = [&](const FrameSet& s) {
      for (int cam = 0; cam < 2; ++cam) {
        EXPECT_TRUE(s.images[cam].has_value());
        if (!s.images[cam]) continue;
        const CameraImage& img = *s.images[cam];
        for (int y = 0; y < 48; y += 11) {
          for (int x = 0; x < 64; x += 7) EXPECT_EQ(img.data[y * img.step + x], (x * 3 + y * 5 + k * 7 + cam * 11) % 256);
        }
      }
      ++k;
      return Status::Ok();
    };
    ASSERT_TRUE((*reader)->Read(cb).ok());
    EXPECT_EQ(k, frames);
    auto poses = evaluation::LoadTrajectory(*dir_ + "/" + name, "/mocap/pose");
    ASSERT_TRUE(poses.ok()) << poses.status().ToString();
    auto tf = evaluation::LoadTrajectory(*dir_ + "/" + name, evaluation::TrajectorySource{"/tf", "map", "base_link", ""});
    ASSERT_TRUE(tf.ok()) << tf.status().ToString();
    ASSERT_EQ(poses->poses.size(), (*manifest_)["poses"].size());
    ASSERT_EQ(tf->poses.size(), poses->poses.size());
    for (size_t i = 0; i < tf->poses.size(); ++i) {
      EXPECT_EQ(tf->poses[i].t_ns, poses->poses[i].t_ns);
      EXPECT_EQ(tf->poses[i].pose.translation(), poses->poses[i].pose.translation());
    }
  }
}

}  // namespace
}  // namespace omni::formats
