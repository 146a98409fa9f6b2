// Omni-VINS end to end through the batch driver: a short simulated flight of the four-fisheye
// rig against its ground truth, the real EuRoC snippet (stereo pinhole) against Vicon, options.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <set>

#include "ate.h"
#include "omni/core/file_util.h"
#include "omni/core/options_schema.h"
#include "omni/evaluation/trajectory_eval.h"
#include "omni/evaluation/trajectory_metrics.h"
#include "omni/formats/euroc.h"
#include "omni/formats/ros2_messages.h"
#include "omni/formats/trajectory_io.h"
#include "omni/sim/simulator.h"
#include "omni/vio/batch_vio.h"
#include "omni/vio/pipeline.h"
#include "reference_rig.h"
#include "test_data.h"
#include "tracks.h"

namespace omni::vio {
namespace {

using testing::AteSe3;

// A circle flight of the reference rig at 640x360 into dir (f.mcap, gt.tum).
Result<sim::SimSummary> SimulateCircle(const std::string& dir, double duration_s) {
  sim::SimOptions so;
  so.width = 640;
  so.height = 360;
  so.trajectory.duration_s = duration_s;
  so.trajectory.scenario = sim::Scenario::kCircle;
  return sim::Simulate(testing::ReferenceRig(), so, dir + "/f.mcap", dir + "/gt.tum", "");
}

TEST(BatchVio, ShortSimulatedFlightAgainstGroundTruth) {
  const std::string dir = testing::MakeTempDir();
  auto s = SimulateCircle(dir, 12.0);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  BatchVioOptions o;
  o.log_path = dir + "/f.mcap";
  o.out_tum = dir + "/vio.tum";
  o.out_log = dir + "/vio.mcap";
  auto r = RunBatchVio(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::printf("%s", r->BriefReport().c_str());
  EXPECT_EQ(r->failures, 0);
  EXPECT_EQ(r->frames, 241);
  for (double m : r->mean_tracks) EXPECT_GT(m, 50);
  const double ate = AteSe3(dir + "/gt.tum", dir + "/vio.tum");
  std::printf("ATE (SE3) over %.1f m: %.4f m\n", s->length_m, ate);
  // Measured 0.0054 m on this flight (0.012 before the analytic Jacobians and the keyframe stage);
  // the target (40-70 m flights) is 0.05 m.
  EXPECT_LT(ate, 0.05);
  // Started in flight (5 s in, moving at ~0.7 m/s): initialization from motion.
  BatchVioOptions late = o;
  late.start_s = 5.0;
  late.out_tum = dir + "/vio_late.tum";
  late.out_log.clear();
  auto r2 = RunBatchVio(late);
  ASSERT_TRUE(r2.ok()) << r2.status().ToString();
  EXPECT_TRUE(r2->started_moving);
  EXPECT_EQ(r2->failures, 0);
  const double ate_late = AteSe3(dir + "/gt.tum", dir + "/vio_late.tum");
  std::printf("started in flight: ATE (SE3) %.4f m\n", ate_late);
  EXPECT_LT(ate_late, 0.05);
  EXPECT_TRUE(r->started_moving == false);
  // The output log carries the odometry at frame rate and IMU rate.
  auto log = formats::LogReader::Open(o.out_log);
  ASSERT_TRUE(log.ok());
  std::map<std::string, int> counts;
  formats::LogReader::Callbacks cb;
  cb.on_pose = [&](const std::string& topic, const formats::StampedPose&) {
    ++counts[topic];
    return Status::Ok();
  };
  ASSERT_TRUE((*log)->Read(cb).ok());
  EXPECT_GT(counts["/vio/odometry"], 200);
  EXPECT_GT(counts["/vio/odometry_imu"], 4000);
  // The feature tracks, one PointCloud2 per frame set: each feature's pixel unprojects to its
  // bearing through its camera's model, and ids continue from frame to frame.
  const Rig rig = (*log)->rig().value();
  int track_msgs = 0, checked = 0, continued = 0;
  std::set<uint32_t> prev_ids;
  ASSERT_TRUE(testing::ForEachTrackMessage(**log, "/vio/tracks", [&](int64_t, const std::vector<formats::TrackPoint>& points) {
    std::set<uint32_t> ids;
    for (size_t i = 0; i < points.size(); ++i) {
      const formats::TrackPoint& t = points[i];
      ids.insert(t.id);
      continued += prev_ids.count(t.id);
      if (i % 50 != 0 || !std::isfinite(t.uv.x())) continue;
      Eigen::Vector3d ray;
      EXPECT_TRUE(rig.cameras.at(t.camera).model->Unproject(t.uv.cast<double>(), &ray));
      EXPECT_LT((ray - t.bearing.cast<double>()).norm(), 1e-4);  // float32 storage.
      ++checked;
    }
    prev_ids = std::move(ids);
    ++track_msgs;
  }));
  EXPECT_EQ(track_msgs, r->frames);
  EXPECT_GT(checked, 1000);
  EXPECT_GT(continued, 300 * (track_msgs - 1));  // ~90 of 100 features a camera carry on.

  // The keyframes' covariance (estimate_covariance) against their actual error. The estimate's
  // frame is fixed at its first keyframe (position and yaw by the prior), so the error is taken
  // after aligning the two trajectories there; NEES = e^T P^-1 e of the position (3 dof).
  auto gt = formats::ReadTrajectory(dir + "/gt.tum");
  ASSERT_TRUE(gt.ok());
  std::map<int64_t, SE3> gt_at;
  for (const auto& p : *gt) gt_at[p.t_ns] = p.pose;
  auto reader = formats::LogReader::Open(o.log_path);
  ASSERT_TRUE(reader.ok());
  VioConfig config;
  config.estimator.estimate_covariance = true;
  auto vio = VioPipeline::Create((*reader)->rig().value(), {}, config);
  ASSERT_TRUE(vio.ok());
  std::optional<SE3> align;
  std::vector<double> nees, sigma_m, err_m, nees_rot;
  formats::LogReader::Callbacks feed;
  feed.on_imu = [&](const formats::ImuSample& m) {
    (*vio)->AddImu(m);
    return Status::Ok();
  };
  feed.on_frame_set = [&](const formats::FrameSet& fs) -> Status {
    OMNI_ASSIGN_OR_RETURN(std::optional<FrameUpdate> up, (*vio)->AddFrameSet(fs));
    auto g = gt_at.lower_bound(fs.t_ns - 1'000'000);
    if (!up || !up->keyframe || g == gt_at.end() || std::llabs(g->first - fs.t_ns) > 1'000'000) return Status::Ok();
    if (!align) align = g->second * up->state.T_world_imu.Inverse();
    if (!up->state.has_covariance) return Status::Ok();
    const Eigen::Vector3d e = g->second.translation() - (*align * up->state.T_world_imu).translation();
    const Eigen::Matrix3d P = align->rotation() * up->state.covariance.topLeftCorner<3, 3>() * align->rotation().transpose();
    nees.push_back(e.dot(P.ldlt().solve(e)));
    // Attitude: R_gt = Exp(e_r) R_est (aligned), e_r in the world frame.
    const SE3 est = *align * up->state.T_world_imu;
    const Eigen::Vector3d er = LogSO3(g->second.so3() * est.so3().inverse());
    const Eigen::Matrix3d Pr = align->rotation() * up->state.covariance.block<3, 3>(3, 3) * align->rotation().transpose();
    nees_rot.push_back(er.dot(Pr.ldlt().solve(er)));
    sigma_m.push_back(std::sqrt(P.trace()));
    err_m.push_back(e.norm());
    return Status::Ok();
  };
  ASSERT_TRUE((*reader)->Read(feed).ok());
  ASSERT_GT(nees.size(), 20u);
  double mean_nees = 0, mean_nees_rot = 0;
  for (double x : nees) mean_nees += x / nees.size();
  for (double x : nees_rot) mean_nees_rot += x / nees_rot.size();
  std::printf("covariance: %zu keyframes, mean NEES position %.2f, attitude %.2f (3 if consistent), last sigma %.4f m, last error %.4f m\n", nees.size(),
              mean_nees, mean_nees_rot, sigma_m.back(), err_m.back());
  for (size_t i = 0; i < nees.size(); i += std::max<size_t>(1, nees.size() / 8))
    std::printf("  kf %zu: sigma %.4f m, error %.4f m, NEES %.2f\n", i, sigma_m[i], err_m[i], nees[i]);
  // Measured: position NEES 0.38 (sigma ~2.8x the error's spread: conservative), sigma growing
  // from 2 mm to 1.5 cm with the distance flown (VIO's unobservable drift); attitude 0.07 (the
  // configured pixel noise, 0.2 px + 0.1 px/s, is pessimistic for rendered images; the 0.15 px
  // Huber threshold and the gyro-aided RANSAC shrank the errors, not the sigma: 0.58 and 0.08
  // before the RANSAC, this flight's ATE 2.3 -> 1.8 mm). Consistent would be 3; the bounds allow
  // sigma within about a factor 3 (position) / 8 (attitude) of that, and no single keyframe beyond
  // the chi-square(3) 1e-6 tail (30): a covariance that ignored the drift or the landmarks'
  // uncertainty, or was scaled wrong, falls outside.
  EXPECT_GT(mean_nees, 0.3);
  EXPECT_LT(mean_nees, 12.0);
  EXPECT_GT(mean_nees_rot, 0.05);
  EXPECT_LT(mean_nees_rot, 12.0);
  for (double x : nees) EXPECT_LT(x, 30.0);
  for (double x : nees_rot) EXPECT_LT(x, 30.0);
  EXPECT_GT(sigma_m.back(), 3 * sigma_m.front());
}

// Online calibration on a flight with rotational excitation (random path, 2 m/s^2, yaw following
// the path): the images are 10 ms late against the IMU (the log's calibration says so), and the
// runs are given a calibration that is wrong, through --camchain.
// A 12 s circle with the simulator's exact observations (/sim/tracks), 100 points per camera.
sim::SimOptions OracleCircle() {
  sim::SimOptions so;
  so.width = 64;  // The oracle's features do not come from the images.
  so.height = 36;
  so.trajectory.duration_s = 12.0;
  so.trajectory.scenario = sim::Scenario::kCircle;
  so.oracle_tracks = 100;
  return so;
}

// The estimator against the simulator as an oracle: fed the exact observations of scene points
// (/sim/tracks) instead of tracked ones, with a perfect IMU it reproduces the ground truth (the
// factors, the marginalization prior and the IMU integration add no error of their own); with the
// IMU's noise it stays within a few millimetres; without the cross-camera observations (the
// rig's baselines) the same noisy IMU leaves it several times worse. A log without /sim/tracks is
// refused by name.
TEST(BatchVio, ExactFeaturesGiveTheEstimatorsOwnFloor) {
  const std::string dir = testing::MakeTempDir();
  sim::SimOptions so = OracleCircle();
  const auto ate_of = [&](const std::string& name, bool imu_noise, bool cross) {
    so.imu_noise = imu_noise;
    auto s = sim::Simulate(testing::ReferenceRig(), so, dir + "/" + name + ".mcap", dir + "/" + name + ".gt.tum", "");
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    BatchVioOptions o;
    o.log_path = dir + "/" + name + ".mcap";
    o.out_tum = dir + "/" + name + ".tum";
    o.oracle_tracks = true;
    o.config.frontend.cross_camera = cross;
    auto r = RunBatchVio(o);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    if (!r.ok()) return 1e9;
    EXPECT_EQ(r->failures, 0);
    if (cross) {
      EXPECT_GT(r->mean_cross, 100);
    }
    const double ate = AteSe3(dir + "/" + name + ".gt.tum", o.out_tum);
    std::printf("%s: ATE %.6f m\n%s", name.c_str(), ate, r->BriefReport().c_str());
    return ate;
  };
  EXPECT_LT(ate_of("exact", false, true), 1e-4);  // Measured < 1e-6 m (30 s, 640x360).
  const double noisy = ate_of("imu_noise", true, true);
  EXPECT_LT(noisy, 0.006);  // Measured 0.0031 m on a 30 s circle.
  EXPECT_GT(ate_of("imu_noise_no_cross", true, false), 2 * noisy);
  BatchVioOptions none;
  none.log_path = dir + "/none.mcap";
  so.oracle_tracks = 0;
  so.trajectory.duration_s = 5.0;
  ASSERT_TRUE(sim::Simulate(testing::ReferenceRig(), so, none.log_path, "", "").ok());
  none.oracle_tracks = true;
  none.out_tum = dir + "/none.tum";
  auto r = RunBatchVio(none);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().ToString().find("/sim/tracks"), std::string::npos) << r.status().ToString();
}

// --oracle-noise: the exact observations with white noise, an unbiased tracker of that accuracy.
// With a perfect IMU the error is then the features' alone: it grows with the noise, a run is
// reproducible from its seed and another seed is another draw. Bad values are refused by name.
TEST(BatchVio, OracleNoiseIsTheFeaturesErrorAlone) {
  const std::string dir = testing::MakeTempDir();
  sim::SimOptions so = OracleCircle();
  so.imu_noise = false;
  ASSERT_TRUE(sim::Simulate(testing::ReferenceRig(), so, dir + "/f.mcap", dir + "/gt.tum", "").ok());
  const auto run = [&](double noise_px, uint64_t seed, const std::string& name) -> std::string {
    BatchVioOptions o;
    o.log_path = dir + "/f.mcap";
    o.out_tum = dir + "/" + name + ".tum";
    o.oracle_tracks = true;
    o.oracle_noise_px = noise_px;
    o.oracle_seed = seed;
    auto r = RunBatchVio(o);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    if (r.ok()) {
      EXPECT_EQ(r->failures, 0);
    }
    return o.out_tum;
  };
  const double exact = AteSe3(dir + "/gt.tum", run(0, 1, "exact"));
  const std::string a = run(0.1, 1, "a"), b = run(0.1, 1, "b"), c = run(0.1, 2, "c"), d = run(0.3, 1, "d");
  const double ate_a = AteSe3(dir + "/gt.tum", a), ate_c = AteSe3(dir + "/gt.tum", c), ate_d = AteSe3(dir + "/gt.tum", d);
  std::printf("ATE exact %.6f m, 0.1 px %.6f / %.6f m (seeds 1, 2), 0.3 px %.6f m\n", exact, ate_a, ate_c, ate_d);
  EXPECT_LT(exact, 1e-4);
  EXPECT_GT(ate_a, 10 * exact);
  EXPECT_LT(ate_a, 0.005);      // Measured 0.0011-0.0012 m (seeds 1, 2).
  EXPECT_GT(ate_d, 2 * ate_a);  // Measured 3.4x: the error goes with the noise.
  const auto bytes = [](const std::string& path) {
    Result<std::string> r = ReadFileToString(path);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? *r : std::string();
  };
  EXPECT_EQ(bytes(a), bytes(b));
  EXPECT_NE(bytes(a), bytes(c));
  BatchVioOptions bad;
  bad.log_path = dir + "/f.mcap";
  bad.out_tum = dir + "/bad.tum";
  bad.oracle_noise_px = 0.1;
  auto r = RunBatchVio(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("--oracle-noise: needs --oracle-tracks"), std::string::npos) << r.status().ToString();
  bad.oracle_tracks = true;
  bad.oracle_noise_px = -1;
  r = RunBatchVio(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("--oracle-noise: -1 px"), std::string::npos) << r.status().ToString();
}

// A fixed-yaw flight keeps its attitude: the accelerometer's bias across gravity and a tilt of the
// whole trajectory cannot be told apart, and only the start's bias prior holds that direction.
// With exact features and a noisy IMU whose bias did not start at zero (omni sim --accel-bias:
// [0.014, -0.028, -0.060] m/s^2 here), a loose prior (0.1 m/s^2, the value before) let the window
// tilt by a few mrad and back, the keyframes' positions following; the default holds it.
// Measured (12 s circle): 0.0047 m against 0.0010 m.
TEST(BatchVio, FixedYawTiltHeldByTheStartsBiasPrior) {
  const std::string dir = testing::MakeTempDir();
  sim::SimOptions so = OracleCircle();
  so.trajectory.yaw = sim::YawMode::kFixed;
  so.accel_turn_on_bias = 0.05;
  auto s = sim::Simulate(testing::ReferenceRig(), so, dir + "/f.mcap", dir + "/gt.tum", "");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  std::printf("%s", s->ToText().c_str());
  const auto ate_of = [&](double sigma) {
    BatchVioOptions o;
    o.log_path = dir + "/f.mcap";
    o.out_tum = dir + "/" + std::to_string(sigma) + ".tum";
    o.oracle_tracks = true;
    o.config.estimator.init_accel_bias_sigma = sigma;
    auto r = RunBatchVio(o);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    if (!r.ok()) return 1e9;
    EXPECT_EQ(r->failures, 0);
    const double ate = AteSe3(dir + "/gt.tum", o.out_tum);
    std::printf("init_accel_bias_sigma %.3f: ATE %.5f m\n", sigma, ate);
    return ate;
  };
  const double held = ate_of(EstimatorOptions().init_accel_bias_sigma), loose = ate_of(0.1);
  EXPECT_LT(held, 0.0025);
  EXPECT_LT(held, 0.5 * loose);
  BatchVioOptions bad;
  bad.log_path = dir + "/f.mcap";
  bad.out_tum = dir + "/bad.tum";
  bad.config.estimator.init_accel_bias_sigma = 0;
  EXPECT_FALSE(RunBatchVio(bad).ok());
}

TEST(BatchVio, OnlineCalibrationRecoversTimeOffsetAndExtrinsics) {
  const std::string dir = testing::MakeTempDir();
  sim::SimOptions so;
  so.width = 640;
  so.height = 360;
  so.trajectory.duration_s = 14.0;
  so.trajectory.scenario = sim::Scenario::kRandom;
  so.trajectory.yaw = sim::YawMode::kFollow;
  so.trajectory.max_speed_mps = 2.0;
  so.trajectory.max_accel_mps2 = 2.0;
  so.cam_imu_time_offset_s = 0.010;
  auto s = sim::Simulate(testing::ReferenceRig(), so, dir + "/f.mcap", dir + "/gt.tum", "");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  auto reader = formats::LogReader::Open(dir + "/f.mcap");
  ASSERT_TRUE(reader.ok());
  const Rig truth = (*reader)->rig().value();
  auto run = [&](const std::string& name, const Rig& calib, bool extrinsics, bool time_offset, const std::string& out_camchain = "") {
    BatchVioOptions o;
    o.log_path = dir + "/f.mcap";
    o.camchain = dir + "/" + name + ".yaml";
    EXPECT_TRUE(SaveKalibrCamchain(calib, o.camchain).ok());
    o.out_tum = dir + "/" + name + ".tum";
    o.out_camchain = out_camchain;
    o.config.estimator.estimate_extrinsics = extrinsics;
    o.config.estimator.estimate_time_offset = time_offset;
    auto r = RunBatchVio(o);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    const double ate = r.ok() ? AteSe3(dir + "/gt.tum", o.out_tum) : 1e9;
    std::printf("%s: ATE %.4f m\n%s", name.c_str(), ate, r.ok() ? r->BriefReport().c_str() : "");
    return std::make_pair(ate, r.ok() ? *r : BatchVioSummary());
  };

  // With the log's own calibration: the trajectory is on the IMU clock (stamps + 10 ms), as the
  // ground truth is.
  const auto [ate_truth, sum_truth] = run("truth", truth, false, false);
  auto traj = formats::ReadTrajectory(dir + "/truth.tum");
  ASSERT_TRUE(traj.ok());
  EXPECT_EQ((traj->front().t_ns - 10'000'000) % 50'000'000, 0) << traj->front().t_ns;  // Frames at 20 Hz from 0.
  // The time offset: a calibration without it (0 instead of 10 ms).
  Rig no_offset = truth;
  for (RigCamera& c : no_offset.cameras) c.timeshift_cam_imu_s = 0;
  const auto [ate_wrong_t, sum_wrong_t] = run("no_offset", no_offset, false, false);
  const auto [ate_td, sum_td] = run("no_offset_estimated", no_offset, false, true);
  EXPECT_EQ(sum_td.failures, 0);
  // Measured 9.8 ms on the 20 s version of this flight (10 ms left unmodelled: ATE 1.5 -> 0.9 cm);
  // on smooth flights (the 0.6 m/s^2 infinity) the offset is weakly observable (off by ~3 ms).
  EXPECT_NEAR(sum_td.calibration.time_offset_s, 0.010, 0.002);
  EXPECT_LT(ate_td, ate_wrong_t);
  EXPECT_LT(ate_truth, ate_wrong_t);

  // The extrinsics: every camera 1 degree (about its own random axis) and 1 cm off.
  Rig off = truth;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  for (RigCamera& c : off.cameras) {
    const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized(), dt = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * 0.01;
    c.T_cam_imu = SE3(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180.0, axis)), dt) * *c.T_cam_imu;
    c.T_cn_cnm1.reset();
  }
  const auto [ate_wrong_x, sum_wrong_x] = run("extrinsics_off", off, false, false);
  const std::string refined = dir + "/refined.yaml";
  const auto [ate_x, sum_x] = run("extrinsics_estimated", off, true, false, refined);
  EXPECT_EQ(sum_x.failures, 0);
  auto back = LoadKalibrCamchain(refined);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(sum_x.calibration.T_imu_cam.size(), truth.cameras.size());
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    const SE3 before = *off.cameras[c].T_cam_imu * truth.cameras[c].T_cam_imu->Inverse();
    const SE3 after = *back->cameras[c].T_cam_imu * truth.cameras[c].T_cam_imu->Inverse();
    const double rot_before = LogSO3(before.so3()).norm() * 180 / M_PI, rot_after = LogSO3(after.so3()).norm() * 180 / M_PI;
    std::printf("cam%zu: %.2f deg %.1f mm from the truth (given %.2f deg %.1f mm)\n", c, rot_after, after.translation().norm() * 1e3, rot_before,
                before.translation().norm() * 1e3);
    // The file is the summary's estimate.
    EXPECT_LT((sum_x.calibration.T_imu_cam[c].Inverse().translation() - back->cameras[c].T_cam_imu->translation()).norm(), 1e-9);
    // Measured 0.07-0.14 deg here (0.05-0.11 on the 20 s flight): the rotation is well observed.
    // The lever arm is not, on a flight this short (it shows through rotation only): 10-15 mm
    // here, 3-5 mm on the 20 s flight; it must stay within its prior (2 cm) of the truth.
    EXPECT_LT(rot_after, 0.3);
    EXPECT_LT(after.translation().norm(), 0.025);
    EXPECT_NEAR(back->cameras[c].timeshift_cam_imu_s, 0.010, 1e-12);  // Not estimated: the given one.
  }
  // Between cameras (the position of one camera in the next one's frame, which the cross-camera
  // landmarks measure).
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    const size_t d = (c + 1) % truth.cameras.size();
    auto rel = [&](const Rig& r) { return *r.cameras[d].T_cam_imu * r.cameras[c].T_cam_imu->Inverse(); };
    const double e_before = (rel(off).translation() - rel(truth).translation()).norm(), e_after = (rel(*back).translation() - rel(truth).translation()).norm();
    std::printf("cam%zu in cam%zu: %.1f mm from the truth (given %.1f mm)\n", c, d, e_after * 1e3, e_before * 1e3);
  }
  // Measured 7.3 -> 1.4 cm on the 20 s flight (1.0 with the true calibration).
  EXPECT_LT(ate_x, 0.5 * ate_wrong_x);
  EXPECT_LT(ate_x, 0.05);

  // Nothing estimated: no calibration file to write.
  BatchVioOptions bad;
  bad.log_path = dir + "/f.mcap";
  bad.out_tum = dir + "/x.tum";
  bad.out_camchain = dir + "/x.yaml";
  auto r = RunBatchVio(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("--out-camchain"), std::string::npos);
  // A camchain of another rig is refused, naming the file.
  Rig two = truth;
  two.cameras.resize(2);
  ASSERT_TRUE(SaveKalibrCamchain(two, dir + "/two.yaml").ok());
  bad.out_camchain.clear();
  bad.camchain = dir + "/two.yaml";
  r = RunBatchVio(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("two.yaml"), std::string::npos) << r.status().message();
}

TEST(BatchVio, EurocSnippetStereoAgainstVicon) {
  const std::string euroc = testing::SharedData("euroc_v1_01_micro");
  OMNI_REQUIRE_DATA(euroc);
  const std::string dir = testing::MakeTempDir();
  formats::EurocImportOptions io;
  io.gt_path = euroc + "/groundtruth_V1_01_easy_raw_tum_from_open_vins.txt";
  auto imp = formats::ImportEuroc(euroc, dir + "/e.mcap", io);
  ASSERT_TRUE(imp.ok()) << imp.status().ToString();
  BatchVioOptions o;
  o.log_path = dir + "/e.mcap";
  o.out_tum = dir + "/vio.tum";
  o.cameras = {0, 1};
  auto r = RunBatchVio(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::printf("%s", r->BriefReport().c_str());
  const double ate = AteSe3(io.gt_path, dir + "/vio.tum");
  std::printf("EuRoC V1_01 snippet ATE (SE3): %.4f m\n", ate);
  EXPECT_FALSE(r->started_moving);  // Standing (rotors vibrating: the IMU spread is not the test).
  EXPECT_LT(ate, 0.05);
}

// The finer preset (batch_vio/presets/fine.yaml): the cylinder's size and every threshold and noise
// in its pixels differ from the defaults, by the ratio of the focal lengths (the same in angle, and
// the same field of view), nothing else (the windows, the features' spacing and the LK's step
// tolerance stay in pixels); and it tracks a short flight.
TEST(BatchVio, FinePresetScalesTheCylinderAndItsPixelsTogether) {
  VioConfig fine;
  ASSERT_TRUE(LoadOptionsYaml("batch_vio/presets/fine.yaml", &fine).ok());
  const VioConfig def;
  EXPECT_EQ(fine.frontend.cylinder_fov_deg, def.frontend.cylinder_fov_deg);
  const double scale = static_cast<double>(fine.frontend.cylinder_width) / def.frontend.cylinder_width;  // Of the focal lengths.
  EXPECT_GT(scale, 1.2);
  VioConfig back = fine;  // The preset with its pixels scaled back to the default cylinder's.
  back.frontend.cylinder_width = static_cast<int>(std::lround(fine.frontend.cylinder_width / scale));
  back.frontend.cylinder_height = static_cast<int>(std::lround(fine.frontend.cylinder_height / scale));
  for (double* px : {&back.frontend.fb_threshold_px, &back.frontend.ransac_threshold_px, &back.frontend.cross_epipolar_px, &back.frontend.refine_max_shift_px,
                     &back.estimator.pixel_sigma, &back.estimator.pixel_sigma_per_s, &back.estimator.huber_px, &back.estimator.outlier_px,
                     &back.estimator.keyframe_parallax_px}) {
    *px /= scale;
  }
  EXPECT_EQ(DumpOptionsYaml(back), DumpOptionsYaml(def));

  const std::string dir = testing::MakeTempDir();
  auto s = SimulateCircle(dir, 8.0);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  BatchVioOptions o;
  o.log_path = dir + "/f.mcap";
  o.out_tum = dir + "/vio.tum";
  o.config = fine;
  auto r = RunBatchVio(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->failures, 0);
  for (double m : r->mean_tracks) EXPECT_GT(m, 50);
  const double ate = AteSe3(dir + "/gt.tum", dir + "/vio.tum");
  std::printf("fine preset: ATE (SE3) over %.1f m: %.4f m\n", s->length_m, ate);
  EXPECT_LT(ate, 0.05);  // The default's bound on its 12 s flight (the 0.05 m).
}

TEST(BatchVio, ConfigRoundTripAndErrors) {
  VioConfig c;
  c.estimator.window = 7;
  c.frontend.max_features = 50;
  const std::string dir = testing::MakeTempDir();
  const std::string yaml = DumpOptionsYaml(c);
  ASSERT_TRUE(WriteFileAtomically(dir + "/v.yaml", yaml).ok());
  VioConfig back;
  ASSERT_TRUE(LoadOptionsYaml(dir + "/v.yaml", &back).ok());
  EXPECT_EQ(back.estimator.window, 7);
  EXPECT_EQ(back.frontend.max_features, 50);
  EXPECT_EQ(DumpOptionsYaml(back), yaml);
  ASSERT_TRUE(WriteFileAtomically(dir + "/bad.yaml", "estimator:\n  windows: 3\n").ok());
  Status s = LoadOptionsYaml(dir + "/bad.yaml", &back);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("estimator.windows"), std::string::npos) << s.message();
  BatchVioOptions o;
  o.log_path = dir + "/missing.mcap";
  o.out_tum = dir + "/x.tum";
  auto r = RunBatchVio(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("missing.mcap"), std::string::npos);
  EXPECT_FALSE(testing::PathExists(dir + "/x.tum"));
}

}  // namespace
}  // namespace omni::vio

namespace omni::vio {
namespace {

// The front end's gyro prediction: the IMU's rotation between two frame stamps, from a constant
// rate (exact for midpoint integration), shifted by the rig's camera-IMU timeshift, and nothing
// where the samples do not cover the interval.
TEST(Estimator, RotationBetweenFramesIntegratesTheGyro) {
  Rig rig = testing::ReferenceRig();
  for (RigCamera& c : rig.cameras) c.timeshift_cam_imu_s = 0.002;
  Result<std::unique_ptr<Estimator>> e = Estimator::Create(rig, {0, 1, 2, 3}, 100.0, EstimatorOptions{});
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  const Eigen::Vector3d w(0.3, -1.2, 2.5);  // rad/s
  for (int i = 0; i <= 100; ++i) {
    formats::ImuSample s;
    s.t_ns = 1'000'000'000LL + 2'000'000LL * i;  // 500 Hz, 1.0 .. 1.2 s.
    s.gyro = w, s.accel = Eigen::Vector3d(0, 0, 9.81);
    (*e)->AddImu(s);
  }
  // Image stamps 1.01 .. 1.06 s are IMU times 1.012 .. 1.062 s.
  std::optional<Eigen::Matrix3d> R = (*e)->RotationBetweenFrames(1'010'000'000LL, 1'060'000'000LL);
  ASSERT_TRUE(R.has_value());
  const Eigen::Matrix3d expect = ExpSO3(w * 0.05).toRotationMatrix();
  EXPECT_LT((*R - expect).norm(), 1e-9);
  EXPECT_FALSE((*e)->RotationBetweenFrames(990'000'000LL, 1'050'000'000LL).has_value());    // Before the first sample.
  EXPECT_FALSE((*e)->RotationBetweenFrames(1'150'000'000LL, 1'199'000'000LL).has_value());  // 1.201 s: past the last.
  EXPECT_FALSE((*e)->RotationBetweenFrames(1'060'000'000LL, 1'010'000'000LL).has_value());  // Backwards.
}

}  // namespace
}  // namespace omni::vio
