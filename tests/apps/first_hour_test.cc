// The first hour of a new user (issue #43): every "silent wrong answer" and "error that does not say
// what to do" that a newcomer met, as the command line shows it. Each case failed before the change
// (a number with no warning, exit 0 on part of a log, a flag ignored, an internal name in an error).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/core/rig.h"
#include "omni/formats/log.h"
#include "omni/formats/trajectory_io.h"
#include "test_data.h"

namespace omni {
namespace {

using RunResult = testing::CommandRun;
RunResult RunOmni(const std::string& args) { return testing::RunBinary(OMNI_BINARY, args); }

bool Has(const RunResult& r, const std::string& what) { return r.output.find(what) != std::string::npos; }

// One small flight for every case (8 s, 320x180: a few seconds to make), and a copy cut in half
// (a crash, or a copy that did not finish).
class FirstHour : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir());
    const RunResult r = RunOmni("sim --scenario infinity --yaw follow --duration 8 --resolution 320x180 --out " + *dir_ + "/f.mcap --gt-tum " + *dir_ +
                                "/gt.tum --gt-cloud " + *dir_ + "/gt.ply");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    std::ifstream in(*dir_ + "/f.mcap", std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(*dir_ + "/cut.mcap", std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string D(const std::string& name) { return *dir_ + "/" + name; }
  static std::string* dir_;
};
std::string* FirstHour::dir_ = nullptr;

// Before: omni vio processed the first half of a cut log, said nothing and exited 0. Now the
// kernels refuse it, name the damage and `omni recover`, and write nothing; --allow-damaged
// processes what can be read, with a warning that gives the readable span.
TEST_F(FirstHour, ADamagedLogIsRefusedNamingRecover) {
  RunResult r = RunOmni("vio " + D("cut.mcap") + " --out " + D("cut.tum"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "the log is damaged")) << r.output;
  EXPECT_TRUE(Has(r, "omni recover " + D("cut.mcap") + " --out")) << r.output;
  EXPECT_TRUE(Has(r, "--allow-damaged")) << r.output;
  EXPECT_FALSE(testing::PathExists(D("cut.tum")));
  r = RunOmni("depth " + D("cut.mcap") + " --poses " + D("gt.tum") + " --out-cloud " + D("cut.ply"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "omni recover")) << r.output;
  EXPECT_FALSE(testing::PathExists(D("cut.ply")));
  r = RunOmni("live --replay " + D("cut.mcap") + " --lockstep --no-depth --out " + D("cut_live.tum"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "omni recover")) << r.output;
  r = RunOmni("info " + D("cut.mcap"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r, "omni recover")) << r.output;

  r = RunOmni("vio " + D("cut.mcap") + " --allow-damaged --out " + D("cut.tum"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "--allow-damaged: processing what can be read")) << r.output;
  EXPECT_TRUE(Has(r, "readable messages span")) << r.output;
  auto traj = formats::ReadTrajectory(D("cut.tum"));
  ASSERT_TRUE(traj.ok());
  // About half of the 8 s (what the cut kept), not all of it.
  const double span = (traj->back().t_ns - traj->front().t_ns) * 1e-9;
  EXPECT_LT(span, 6.0);
}

// Before: omni recover rewrote an lz4 log as zstd without saying so. Now it keeps the input's
// compression and says which; --compression changes it.
TEST_F(FirstHour, RecoverKeepsTheInputsCompression) {
  RunResult r = RunOmni("recover " + D("cut.mcap") + " --out " + D("rec.mcap"));
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_TRUE(Has(r, "written with lz4 chunks (as the input)")) << r.output;
  r = RunOmni("info --json " + D("rec.mcap"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "\"compression\": \"lz4\"")) << r.output;
  r = RunOmni("recover " + D("cut.mcap") + " --out " + D("rec_zstd.mcap") + " --compression zstd");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_TRUE(Has(r, "written with zstd chunks\n")) << r.output;
  r = RunOmni("info --json " + D("rec_zstd.mcap"));
  EXPECT_TRUE(Has(r, "\"compression\": \"zstd\"")) << r.output;
  // The repaired log is what the kernels take.
  r = RunOmni("vio " + D("rec.mcap") + " --out " + D("rec.tum"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

// Before: `omni live --replay LOG --duration 3` ran the whole log. Now the replay stops after 3 s
// of the log; lockstep makes the count exact.
TEST_F(FirstHour, LiveReplayHonoursDuration) {
  RunResult r = RunOmni("live --replay " + D("f.mcap") + " --lockstep --no-depth --duration 3 --out " + D("live3.tum"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto short_run = formats::ReadTrajectory(D("live3.tum"));
  ASSERT_TRUE(short_run.ok());
  r = RunOmni("live --replay " + D("f.mcap") + " --lockstep --no-depth --out " + D("live_all.tum"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto full = formats::ReadTrajectory(D("live_all.tum"));
  ASSERT_TRUE(full.ok());
  // The log starts at its first message; its first 3 s hold the 2 s still start and 1 s of flight.
  EXPECT_LE(short_run->back().t_ns - full->front().t_ns, 3'000'000'000LL + 60'000'000LL);
  EXPECT_GT(full->back().t_ns - short_run->back().t_ns, 4'000'000'000LL);
  // The poses it has are the full run's (the same pipeline, in lockstep).
  ASSERT_LE(short_run->size(), full->size());
  for (size_t i = 0; i < short_run->size(); ++i) EXPECT_EQ((*short_run)[i].t_ns, (*full)[i].t_ns);
}

// Before: --cameras 0,0 tracked camera 0 twice; "camera 5 is not in the rig" said nothing of the
// rig. Now both are refused, listing the rig's cameras.
TEST_F(FirstHour, CameraSelectionsAreChecked) {
  for (const char* cmd : {"vio", "live"}) {
    const std::string src = std::string(cmd) == "vio" ? "vio " + D("f.mcap") : "live --replay " + D("f.mcap") + " --lockstep --no-depth";
    RunResult r = RunOmni(src + " --cameras 0,0 --out " + D("x.tum"));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_TRUE(Has(r, "camera 0 is given twice")) << r.output;
    r = RunOmni(src + " --cameras 0,5 --out " + D("x.tum"));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_TRUE(Has(r, "camera 5 is not in the rig, which has 4 cameras: 0 (cam0), 1 (cam1), 2 (cam2), 3 (cam3)")) << r.output;
    EXPECT_FALSE(testing::PathExists(D("x.tum")));
  }
}

// Before: a missing output folder was reported by the writer's temporary name
// (`nodir/.x.partial.tum`), after the whole run. Now the path as typed, with the fix, before any
// work.
TEST_F(FirstHour, AMissingOutputFolderIsNamedAsTypedBeforeTheWork) {
  RunResult r = RunOmni("vio " + D("f.mcap") + " --out " + D("nodir/x.tum"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "cannot write '" + D("nodir/x.tum") + "': the folder '" + D("nodir") + "' does not exist (create it first: mkdir -p")) << r.output;
  EXPECT_FALSE(Has(r, ".partial")) << r.output;
  EXPECT_FALSE(Has(r, "frames:")) << r.output;  // It stopped before processing.
  r = RunOmni("eval ate --ref " + D("gt.tum") + " --est " + D("gt.tum") + " --json " + D("nodir/ate.json"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "'" + D("nodir/ate.json") + "'")) << r.output;
  EXPECT_FALSE(Has(r, ".partial")) << r.output;
  r = RunOmni("depth " + D("f.mcap") + " --poses " + D("gt.tum") + " --out-cloud " + D("nodir/c.ply"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "mkdir -p")) << r.output;
}

// Before: a VIO-posed cloud against the scene (no --align-with) gave 0.45 m mean error, 2%
// completeness and exit 0, and the report named neither input nor alignment. Now the text, JSON
// and report say the clouds are probably in different frames, with the fix; with --align-with
// the report names the alignment and its source, and the cloud is fine.
TEST_F(FirstHour, CloudsInDifferentFramesAreNamedWithTheFix) {
  RunResult r = RunOmni("vio " + D("f.mcap") + " --out " + D("vio.tum"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("depth " + D("f.mcap") + " --poses " + D("vio.tum") + " --out-cloud " + D("vio_cloud.ply") + " --every 4");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("eval cloud --ref " + D("gt.ply") + " --est " + D("vio_cloud.ply") + " --json " + D("c.json") + " --report " + D("c.html"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "probably in different frames")) << r.output;
  EXPECT_TRUE(Has(r, "--align-with")) << r.output;
  Result<std::string> html = ReadFileToString(D("c.html"));
  ASSERT_TRUE(html.ok());
  EXPECT_NE(html->find("different frames"), std::string::npos);
  EXPECT_NE(html->find(D("gt.ply")), std::string::npos);
  EXPECT_NE(html->find("alignment: none"), std::string::npos);

  r = RunOmni("eval ate --ref " + D("gt.tum") + " --est " + D("vio.tum") + " --align posyaw --json " + D("ate.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("eval cloud --ref " + D("gt.ply") + " --est " + D("vio_cloud.ply") + " --align-with " + D("ate.json") + " --json " + D("c2.json") + " --report " +
              D("c2.html"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(Has(r, "different frames")) << r.output;
  html = ReadFileToString(D("c2.html"));
  ASSERT_TRUE(html.ok());
  EXPECT_NE(html->find("alignment: posyaw of " + D("ate.json")), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(*ReadFileToString(D("c2.json")));
  EXPECT_TRUE(j["warnings"].empty()) << j.dump(2);
  EXPECT_GT(j["completeness"]["fraction"].get<double>(), 0.2);
}

// Before: se3 on a short flight's estimate gave degrees of rotation error with a millimetre of
// translation error, silently. The flight's first seconds (the still start and the first metres:
// a short, nearly straight path): the warning names posyaw, which does not warn there.
TEST_F(FirstHour, AnIllConditionedAlignmentIsWarnedInTextAndJson) {
  auto gt = formats::ReadTrajectory(D("gt.tum"));
  ASSERT_TRUE(gt.ok());
  // The reference's first 6 s (the 2 s still start, 4 s and ~0.9 m of flight): a short, nearly straight stretch.
  std::vector<formats::StampedPose> head;
  for (const auto& p : *gt) {
    if (p.t_ns - gt->front().t_ns <= 6'000'000'000LL) head.push_back(p);
  }
  ASSERT_TRUE(formats::WriteTumTrajectory(D("head.tum"), head).ok());
  RunResult r = RunOmni("vio " + D("f.mcap") + " --out " + D("vio_head.tum"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("eval ate --ref " + D("head.tum") + " --est " + D("vio_head.tum") + " --json " + D("head_se3.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "warning: ill-conditioned alignment")) << r.output;
  EXPECT_TRUE(Has(r, "--align posyaw")) << r.output;
  const nlohmann::json j = nlohmann::json::parse(*ReadFileToString(D("head_se3.json")));
  EXPECT_TRUE(j["alignment_check"]["ill_conditioned"].get<bool>());
  r = RunOmni("eval ate --ref " + D("head.tum") + " --est " + D("vio_head.tum") + " --align posyaw");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(Has(r, "ill-conditioned")) << r.output;
  // The ill-conditioned alignment's warning travels to the cloud evaluation that uses it.
  r = RunOmni("depth " + D("f.mcap") + " --poses " + D("gt.tum") + " --out-cloud " + D("gt_cloud.ply") + " --every 8");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("eval cloud --ref " + D("gt.ply") + " --est " + D("gt_cloud.ply") + " --align-with " + D("head_se3.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "head_se3.json carries a warning: ill-conditioned")) << r.output;
}

// Errors that say what to do: a rig without IMU noise names --imu (and omni vio takes it), an
// unknown or missing flag is exit code 64 naming it, an old flag name still works with a warning.
TEST_F(FirstHour, ErrorsSayWhatToDo) {
  // A log whose rig has no IMU noise figures (as `omni import` without --imu makes one).
  Result<Rig> rig = LoadKalibrCamchain("hw/omninxt/fisheye_cams.yaml");
  ASSERT_TRUE(rig.ok());
  rig->imu.reset();
  {
    auto w = formats::LogWriter::Create(D("noimu.mcap"), *rig);
    ASSERT_TRUE(w.ok());
    ASSERT_TRUE((*w)->Close().ok());
  }
  RunResult r = RunOmni("vio " + D("noimu.mcap") + " --out " + D("x.tum"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "no IMU noise parameters")) << r.output;
  EXPECT_TRUE(Has(r, "--imu IMU.yaml")) << r.output;
  r = RunOmni("vio " + D("noimu.mcap") + " --imu hw/omninxt/imu.yaml --out " + D("x.tum"));
  EXPECT_FALSE(Has(r, "no IMU noise parameters")) << r.output;  // Past that (the log has no frames to estimate).
  r = RunOmni("calib extract " + D("f.mcap") + " --out " + D("cam.yaml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // A camera-only camchain (Kalibr's camchain.yaml): the camera and the file are named, with the
  // file that has what is missing.
  Result<Rig> cams = LoadKalibrCamchain(D("cam.yaml"));
  ASSERT_TRUE(cams.ok());
  cams->cameras[2].T_cam_imu.reset();
  ASSERT_TRUE(SaveKalibrCamchain(*cams, D("cams_only.yaml")).ok());
  r = RunOmni("vio " + D("f.mcap") + " --camchain " + D("cams_only.yaml") + " --out " + D("x.tum"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, D("cams_only.yaml") + ": cam2 has no T_cam_imu")) << r.output;
  EXPECT_TRUE(Has(r, "camchain-imucam.yaml")) << r.output;
  // omni import writes what the recorder writes (lz4) unless told otherwise, and names the topics
  // it does not carry over (the log read as a ROS 2 bag: its /mocap/pose is kept, nothing dropped).
  r = RunOmni("import rosbag " + D("f.mcap") + " --camchain " + D("cam.yaml") +
              " --imu hw/omninxt/imu.yaml --topics /cam0/image_raw,/cam1/image_raw,/cam2/image_raw,/cam3/image_raw --out " + D("bag.mcap"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(RunOmni("info --json " + D("bag.mcap")), "\"compression\": \"lz4\""));
  r = RunOmni("import rosbag " + D("f.mcap") + " --camchain " + D("cam.yaml") + " --imu hw/omninxt/imu.yaml --out " + D("bag2.mcap"));
  EXPECT_EQ(r.exit_code, 1) << r.output;  // The camchain's rostopic fields (CAM_A..) are not in it: the topics there are listed.
  EXPECT_TRUE(Has(r, "image topics there: /cam0/image_raw")) << r.output;
  r = RunOmni("camera project --calib " + D("cam.yaml") + " --cam 7 --points " + D("none.csv"));
  EXPECT_TRUE(Has(r, "--calib is now --camchain")) << r.output;
  EXPECT_TRUE(Has(r, "--cam 7: " + D("cam.yaml") + " has 4 cameras: 0 (cam0)")) << r.output;
  r = RunOmni("vio " + D("f.mcap") + " --imu " + D("missing_imu.yaml") + " --out " + D("x.tum"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "missing_imu.yaml")) << r.output;
  r = RunOmni("vio " + D("f.mcap") + " --imu hw/omninxt/imu.yaml --out " + D("imu.tum"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("vio " + D("f.mcap") + " --no-such-flag");
  EXPECT_EQ(r.exit_code, 64) << r.output;
  EXPECT_TRUE(Has(r, "--no-such-flag")) << r.output;
  r = RunOmni("depth " + D("f.mcap") + " --poses " + D("gt.tum") + " --octomap " + D("m.bt") + " --every 8");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "--octomap is now --out-octomap")) << r.output;
  EXPECT_TRUE(testing::PathExists(D("m.bt")));
}

// omni calib compare for scripts: --json with every figure, --fail-* thresholds that set the exit
// code (2, naming the camera and the figure); omni calib target writes the shipped target to print.
TEST_F(FirstHour, CalibCompareThresholdsAndTheTargetToPrint) {
  Result<Rig> rig = LoadKalibrCamchain("hw/omninxt/fisheye_cams.yaml");
  ASSERT_TRUE(rig.ok());
  RigCamera& cam1 = rig->cameras[1];
  cam1.T_cam_imu = SE3(cam1.T_cam_imu->so3(), cam1.T_cam_imu->translation() + Eigen::Vector3d(0.003, 0, 0));
  ASSERT_TRUE(SaveKalibrCamchain(*rig, D("moved.yaml")).ok());
  RunResult r = RunOmni("calib compare hw/omninxt/fisheye_cams.yaml hw/omninxt/fisheye_cams.yaml --json " + D("same.json") + " --fail-px 0.01 --fail-mm 0.01");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  nlohmann::json j = nlohmann::json::parse(*ReadFileToString(D("same.json")));
  ASSERT_EQ(j["cameras"].size(), 4u);
  EXPECT_EQ(j["cameras"][1]["T_cam_imu_mm"].get<double>(), 0.0);
  EXPECT_TRUE(j["cameras"][0]["T_cn_cnm1_mm"].is_null());  // cam0 has no predecessor.
  r = RunOmni("calib compare hw/omninxt/fisheye_cams.yaml " + D("moved.yaml") + " --json " + D("moved.json") + " --fail-mm 1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r, "beyond the threshold: cam1: T_cam_imu 3 mm > 1")) << r.output;
  j = nlohmann::json::parse(*ReadFileToString(D("moved.json")));
  EXPECT_NEAR(j["cameras"][1]["T_cam_imu_mm"].get<double>(), 3.0, 1e-6);
  r = RunOmni("calib compare hw/omninxt/fisheye_cams.yaml " + D("moved.yaml") + " --fail-mm 5");
  EXPECT_EQ(r.exit_code, 0) << r.output;

  r = RunOmni("calib target --out " + D("grid.pdf"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r, "aprilgrid 6x6")) << r.output;
  EXPECT_TRUE(Has(r, "measures 88.0 mm")) << r.output;
  EXPECT_EQ(ReadFileToString(D("grid.pdf"))->rfind("%PDF-", 0), 0u);
  r = RunOmni("calib target --target hw/targets/aprilgrid_a4.yaml --out " + D("grid.svg"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("calib target --out " + D("grid.png"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Has(r, "give a .svg or .pdf file")) << r.output;
  EXPECT_FALSE(testing::PathExists(D("grid.png")));
}

}  // namespace
}  // namespace omni
