// The whole calibration on rendered recordings of the simulator's calibration scenario: from no
// intrinsics at all to the rig and its IMU, against the simulated truth; resumable stages; bad input.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "omni/calibration/intrinsics.h"
#include "omni/calibration/report.h"
#include "omni/calibration/rig_calibration.h"
#include "omni/calibration/rig_comparison.h"
#include "omni/core/file_util.h"
#include "omni/sim/simulator.h"
#include "projected_recording.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::calibration {
namespace {

struct Recording {
  std::string log;
  Rig truth;  // The rendered rig.
  CalibrationTarget target;
};

Recording Simulate(int width, int height, double duration, double time_offset, uint64_t seed, int supersampling) {
  Recording r;
  r.target = CalibrationTarget::KalibrAprilGrid6x6();
  const Rig rig = testing::ReferenceRig();
  sim::SimOptions o;
  o.trajectory.scenario = sim::Scenario::kCalibration;
  o.trajectory.duration_s = duration;
  o.width = width;
  o.height = height;
  o.seed = seed;
  o.cam_imu_time_offset_s = time_offset;
  o.supersampling = supersampling;
  o.mocap_rate_hz = 10;
  Result<TargetImage> pic = RenderTargetImage(r.target, 16);
  EXPECT_TRUE(pic.ok());
  auto board = std::make_shared<sim::Board>();
  board->T_world_board = sim::CalibrationBoardPose(sim::Trajectory::WithDefaults(o.trajectory), 0.87 * r.target.Extent().maxCoeff()) *
                         SE3(Eigen::Quaterniond::Identity(), -r.target.Center());
  board->width = pic->width;
  board->height = pic->height;
  board->pixels = pic->pixels;
  board->metres_per_pixel = pic->metres_per_pixel;
  board->origin_px = pic->origin_px;
  o.scene.board = board;
  r.log = testing::MakeTempDir() + "/calib.mcap";
  Result<sim::SimSummary> s = sim::Simulate(rig, o, r.log);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  Result<Rig> rendered = sim::RenderedRig(rig, width, height);
  EXPECT_TRUE(rendered.ok());
  r.truth = *rendered;
  return r;
}

TEST(CalibE2E, RigAndImuFromARenderedRecordingWithoutAnyIntrinsics) {
  const Recording rec = Simulate(640, 400, 12.0, 0.004, 31, 1);
  const std::string out = testing::MakeTempDir() + "/calib";
  RigCalibrationOptions o;
  o.imu_file = "hw/omninxt/imu.yaml";
  Result<RigCalibrationSummary> s = CalibrateRig(rec.log, rec.target, out, o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  std::cout << s->report;
  const Rig& rig = s->rig;
  ASSERT_EQ(rig.num_cameras(), 4);
  for (int c = 0; c < 4; ++c) {
    double rms = 0;
    const double worst = MaxProjectionDifference(*rec.truth.cameras[c].model, *rig.cameras[c].model, 8, &rms, nullptr, 100 * M_PI / 180);
    const SE3 err_imu = rec.truth.cameras[c].T_cam_imu->Inverse() * *rig.cameras[c].T_cam_imu;
    std::cout << "cam" << c << ": projections vs truth rms " << rms << " max " << worst << " px; T_cam_imu " << 1e3 * err_imu.translation().norm() << " mm "
              << testing::RotationDeg(err_imu) << " deg\n";
    if (c > 0) {
      const SE3 truth = *rec.truth.cameras[c].T_cam_imu * rec.truth.cameras[c - 1].T_cam_imu->Inverse();
      const SE3 err = truth.Inverse() * *rig.cameras[c].T_cn_cnm1;
      std::cout << "  T_cn_cnm1: " << 1e3 * err.translation().norm() << " mm, " << testing::RotationDeg(err) << " deg\n";
      EXPECT_LT(1e3 * err.translation().norm(), 1.0);
      EXPECT_LT(testing::RotationDeg(err), 0.05);
    }
    // 12 s of recording (CI-sized) covers each camera's field of view only in part: the model
    // extrapolates beyond. Measured 0.008-0.088 px rms, 0.02-0.24 px at most over 100 deg (with
    // the junction fit and outlier corners left out; 0.095-0.28 rms and up to 1.5 px before).
    EXPECT_LT(rms, 0.15);
    EXPECT_LT(worst, 0.6);
    EXPECT_LT(1e3 * err_imu.translation().norm(), 2.0);
    EXPECT_LT(testing::RotationDeg(err_imu), 0.1);
  }
  // The reprojection rms (<= 0.2 px) over the joint adjustment of every camera's corners
  // (measured 0.028 px).
  Result<std::string> extrinsics = ReadFileToString(out + "/extrinsics.json");
  ASSERT_TRUE(extrinsics.ok());
  const double joint_rms = nlohmann::json::parse(*extrinsics).at("rms_px").get<double>();
  std::cout << "joint reprojection rms " << joint_rms << " px\n";
  EXPECT_LT(joint_rms, 0.2);
  std::cout << "time offset " << 1e3 * rig.cameras[0].timeshift_cam_imu_s << " ms (truth 4 ms)\n";
  EXPECT_NEAR(rig.cameras[0].timeshift_cam_imu_s, 0.004, 0.0003);
  // The report: the errors of both joint solves before and after, and T_cam_imu's standard
  // deviations (which cover the error against the truth: the corners are weighted as 1 px, more
  // than their noise, so they are wide).
  Result<ReportSummary> report = WriteCalibrationReport(out);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  Result<std::string> html = ReadFileToString(report->html_path);
  ASSERT_TRUE(html.ok());
  for (const char* part : {"Corner errors of the joint adjustment", "Errors of the camera-IMU estimate", "standard deviations", "accelerometer"}) {
    EXPECT_NE(html->find(part), std::string::npos) << part;
  }
  EXPECT_NE(report->text.find("imu std: translation"), std::string::npos) << report->text;
  const nlohmann::json imu_json = nlohmann::json::parse(*ReadFileToString(out + "/imu.json"));
  const std::vector<double> t_std = imu_json.at("std").at("T_cam0_imu_translation_m").get<std::vector<double>>();
  const SE3 err0 = rec.truth.cameras[0].T_cam_imu->Inverse() * *rig.cameras[0].T_cam_imu;
  EXPECT_LT(1e3 * err0.translation().norm(), 4e3 * std::sqrt(t_std[0] * t_std[0] + t_std[1] * t_std[1] + t_std[2] * t_std[2]));
  EXPECT_GT(imu_json.at("errors").at("before").at("gyro_rad_s").at("rms").get<double>(),
            imu_json.at("errors").at("after").at("gyro_rad_s").at("rms").get<double>());
  for (const nlohmann::json& cam : nlohmann::json::parse(*ReadFileToString(out + "/intrinsics.json")).at("cameras")) {
    const nlohmann::json& e = cam.at("errors_px");
    EXPECT_GT(e.at("after").at("count").get<int>(), 1000);
    EXPECT_LE(e.at("after").at("rms").get<double>(), e.at("before").at("rms").get<double>() + 1e-9);
    EXPECT_LT(e.at("after").at("median").get<double>(), 0.1);
  }
  // The camchain loads where OmniKit takes one.
  Result<Rig> loaded = LoadRig(out + "/camchain-imucam.yaml", "hw/omninxt/imu.yaml");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->num_cameras(), 4);
  EXPECT_TRUE(loaded->HasImuExtrinsics());

  // A rerun reads every stage back; a changed stage reruns alone with what follows it.
  Result<RigCalibrationSummary> again = CalibrateRig(rec.log, rec.target, out, o);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->ran.empty());
  EXPECT_EQ(again->reused.size(), 4u);
  o.extrinsics.max_frame_sets = 200;
  Result<RigCalibrationSummary> changed = CalibrateRig(rec.log, rec.target, out, o);
  ASSERT_TRUE(changed.ok());
  EXPECT_EQ(changed->ran, (std::vector<std::string>{"extrinsics", "imu"}));
  // On one thread the solves give the same bits every run (`omni calib run --threads 1`), and a
  // stage that reads the earlier ones back from their files gives the bits it gives after running
  // them: the files of a run from the intrinsics, then of a run from the imu stage, byte for byte.
  // (Two threads differ in the last bits: Ceres sums the cost over its threads in the order they
  // finish.)
  o.intrinsics.threads = o.extrinsics.threads = o.imu.threads = 1;
  std::vector<std::string> first;
  for (int run = 0; run < 2; ++run) {
    o.from = run == 0 ? CalibStage::kIntrinsics : CalibStage::kImu;
    Result<RigCalibrationSummary> from = CalibrateRig(rec.log, rec.target, out, o);
    ASSERT_TRUE(from.ok());
    if (run == 0) {
      EXPECT_EQ(from->ran, (std::vector<std::string>{"intrinsics", "extrinsics", "imu"}));
      EXPECT_EQ(from->reused, (std::vector<std::string>{"detect"}));
    } else {
      EXPECT_EQ(from->ran, (std::vector<std::string>{"imu"}));
    }
    const std::vector<std::string> files = {"intrinsics.json", "detections_refined.json", "extrinsics.json", "imu.json", "camchain-imucam.yaml"};
    for (size_t f = 0; f < files.size(); ++f) {
      Result<std::string> bytes = ReadFileToString(out + "/" + files[f]);
      ASSERT_TRUE(bytes.ok()) << files[f];
      if (run == 0) {
        first.push_back(*bytes);
      } else {
        EXPECT_TRUE(*bytes == first[f]) << files[f] << " differs between the two runs";
      }
    }
  }
  // Without the undistorted refinement the corners far off the intrinsics still stay out of the
  // later stages: the saved detections (read back on a rerun) are the filtered ones.
  o.imu_file.clear();
  o.from.reset();
  o.refine_undistorted = false;
  Result<RigCalibrationSummary> plain = CalibrateRig(rec.log, rec.target, out, o);
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  EXPECT_EQ(plain->ran, (std::vector<std::string>{"intrinsics", "extrinsics"}));
  EXPECT_NE(plain->report.find("outlier corners cam0:"), std::string::npos) << plain->report;
  Result<RecordingDetections> all = RecordingDetections::Load(out + "/detections.json");
  Result<RecordingDetections> kept = RecordingDetections::Load(out + "/detections_refined.json");
  ASSERT_TRUE(all.ok() && kept.ok());
  auto corners = [](const RecordingDetections& d) {
    size_t n = 0;
    for (const auto& cam : d.views)
      for (const TargetObservation& v : cam) n += v.ids.size();
    return n;
  };
  const size_t n_all = corners(*all), n_kept = corners(*kept);
  EXPECT_LT(n_kept, n_all);  // Some are (the detector loses a few junctions on grazing views).
  std::cout << "without the refinement: " << n_kept << " of " << n_all << " corners kept\n" << plain->report;
  Result<RigCalibrationSummary> reread = CalibrateRig(rec.log, rec.target, out, o);
  ASSERT_TRUE(reread.ok());
  EXPECT_TRUE(reread->ran.empty());
}

TEST(CalibE2E, BadInputNamesTheProblemAndKeepsWhatWasDone) {
  const Recording rec = Simulate(320, 200, 5.0, 0.0, 5, 1);
  const std::string out = testing::MakeTempDir() + "/calib";
  RigCalibrationOptions o;
  // A target that the recording does not show (another family size): every camera misses it.
  CalibrationTarget other = rec.target;
  other.tag_rows = other.tag_cols = 2;
  other.tag_size_m = 0.3;
  Result<RigCalibrationSummary> s = CalibrateRig(rec.log, other, out, o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("never sees the target"), std::string::npos) << s.status().message();
  // ... with what to do about it: how to record, and for how long.
  EXPECT_NE(s.status().message().find("Record again, longer"), std::string::npos) << s.status().message();
  EXPECT_NE(s.status().message().find("about 60 s for four cameras"), std::string::npos) << s.status().message();
  EXPECT_TRUE(testing::PathExists(out + "/detections.json"));  // Detection is kept.
  // --imu with a missing noise file.
  o.imu_file = "/nonexistent/imu.yaml";
  s = CalibrateRig(rec.log, rec.target, out, o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("/nonexistent/imu.yaml"), std::string::npos) << s.status().message();
}

}  // namespace
}  // namespace omni::calibration
