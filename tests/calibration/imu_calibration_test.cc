#include "omni/calibration/imu_calibration.h"

#include <gtest/gtest.h>

#include "omni/calibration/extrinsics.h"
#include "omni/sim/simulator.h"
#include "projected_recording.h"
#include "reference_rig.h"

namespace omni::calibration {
namespace {

TEST(ImuCalibration, CamerasToImuAndTimeOffsetFromATargetRecording) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  std::vector<formats::ImuSample> imu;
  const double offset = 0.0063;  // Images 6.3 ms after their stamps.
  const RecordingDetections det = testing::ProjectedRecording(*rig, t, 30.0, 0.1, 5, &imu, offset);
  // The true cameras (the intrinsics and extrinsics stages are tested on their own).
  const testing::TrueCameras truth = testing::TrueCamerasOf(*rig);
  Result<ImuCalibrationResult> r = CalibrateImu(t, det, truth.models, truth.T_cam_cam0, imu, *rig->imu);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::cout << r->BriefReport();
  const SE3 err = rig->cameras[0].T_cam_imu->Inverse() * r->T_cam0_imu;
  const double dt_mm = 1e3 * err.translation().norm();
  const double dr_deg = testing::RotationDeg(err);
  std::cout << "T_cam0_imu: " << dt_mm << " mm, " << dr_deg << " deg from the truth; offset error " << 1e3 * (r->time_offset_s - offset) << " ms\n";
  EXPECT_LT(dt_mm, 2.0);
  EXPECT_LT(dr_deg, 0.1);
  EXPECT_LT(std::abs(r->time_offset_s - offset), 0.0002);
  EXPECT_LT(std::abs(r->initial_time_offset_s - offset), 0.003);  // The cross-correlation alone (its basin: a knot).
  EXPECT_LT(r->reprojection_rms_px, 0.2);
  // The figures before and after the solve, per kind: the solve lowers each kind's rms, the
  // corners end at about the recording's 0.1 px noise (its rms: 0.1 sqrt(2) px).
  EXPECT_GT(r->before.corner_px.rms, r->after.corner_px.rms);
  EXPECT_GT(r->before.gyro.rms, r->after.gyro.rms);
  EXPECT_GT(r->before.accel.rms, r->after.accel.rms);
  EXPECT_NEAR(r->after.corner_px.rms, 0.1 * std::sqrt(2.0), 0.05);
  EXPECT_EQ(r->after.corner_px.count + r->outlier_corners, r->before.corner_px.count);
  EXPECT_EQ(r->after.gyro.count, r->imu_samples);
  EXPECT_NEAR(r->reprojection_rms_px, r->after.corner_px.rms, 1e-12);
  EXPECT_LT(r->outlier_corners, r->before.corner_px.count / 100);  // Gaussian noise: hardly any beyond 1 px.
  EXPECT_NEAR(r->frame_interval_s, 0.05, 1e-9);                    // The recording is 20 Hz.
  ASSERT_TRUE(r->has_covariance);
}

// The covariance under the recording's true corner noise covers the error against the truth; a
// held offset stays at 0 with a warning; gross corner errors are left out by the pass after the
// solve.
TEST(ImuCalibration, CovarianceSwitchesAndTheOutlierPass) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  std::vector<formats::ImuSample> imu;
  const double offset = 0.004;
  const RecordingDetections det = testing::ProjectedRecording(*rig, t, 20.0, 0.1, 9, &imu, offset);
  const testing::TrueCameras truth = testing::TrueCamerasOf(*rig);
  ImuCalibrationOptions o;
  o.corner_sigma_px = 0.1;  // The recording's noise: the covariance is then the estimate's.
  Result<ImuCalibrationResult> r = CalibrateImu(t, det, truth.models, truth.T_cam_cam0, imu, *rig->imu, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::cout << r->BriefReport();
  ASSERT_TRUE(r->has_covariance);
  const SE3& T_true = *rig->cameras[0].T_cam_imu;
  const Eigen::Vector3d dt = r->T_cam0_imu.translation() - T_true.translation();
  const Eigen::AngleAxisd da(r->T_cam0_imu.so3() * T_true.so3().conjugate());
  const Eigen::Vector3d dr_deg = da.angle() * da.axis() * 180 / M_PI;
  for (int i = 0; i < 3; ++i) {
    std::cout << "axis " << i << ": translation error " << 1e3 * dt[i] << " mm (std " << 1e3 * r->translation_std_m[i] << "), rotation error " << dr_deg[i]
              << " deg (std " << r->rotation_std_deg[i] << ")\n";
    // Within 4 standard deviations, and the deviations neither zero nor loose (a covariance of
    // the wrong scale fails one side or the other).
    EXPECT_LT(std::abs(dt[i]), 4 * r->translation_std_m[i] + 1e-5);
    EXPECT_LT(std::abs(dr_deg[i]), 4 * r->rotation_std_deg[i] + 1e-4);
    EXPECT_GT(r->translation_std_m[i], 1e-6);
    EXPECT_LT(r->translation_std_m[i], 1e-3);
    EXPECT_LT(r->rotation_std_deg[i], 0.05);
  }
  std::cout << "offset error " << 1e3 * (r->time_offset_s - offset) << " ms (std " << 1e3 * r->time_offset_std_s << ")\n";
  EXPECT_LT(std::abs(r->time_offset_s - offset), 4 * r->time_offset_std_s + 1e-5);
  EXPECT_GT(r->time_offset_std_s, 1e-7);
  EXPECT_TRUE(r->warnings.empty());
  {
    // The same bits with the heap in another state (Ceres orders the covariance's blocks by their
    // addresses): holes of the control points' sizes left between the runs.
    std::vector<std::vector<double>> holes;
    for (int i = 0; i < 64; ++i) holes.emplace_back(static_cast<size_t>(100 + 37 * i));
    for (size_t i = 0; i < holes.size(); i += 2) std::vector<double>().swap(holes[i]);
    Result<ImuCalibrationResult> again = CalibrateImu(t, det, truth.models, truth.T_cam_cam0, imu, *rig->imu, o);
    ASSERT_TRUE(again.ok());
    EXPECT_TRUE(again->translation_std_m == r->translation_std_m && again->rotation_std_deg == r->rotation_std_deg &&
                again->time_offset_std_s == r->time_offset_std_s)
        << "the covariance differs in the last bits between two runs";
  }

  // Held at 0: exactly 0, said so.
  o.estimate_time_offset = false;
  Result<ImuCalibrationResult> held = CalibrateImu(t, det, truth.models, truth.T_cam_cam0, imu, *rig->imu, o);
  ASSERT_TRUE(held.ok()) << held.status().ToString();
  EXPECT_EQ(held->time_offset_s, 0.0);
  EXPECT_EQ(held->time_offset_std_s, 0.0);
  EXPECT_NEAR(held->initial_time_offset_s, offset, 0.003);
  ASSERT_EQ(held->warnings.size(), 1u);
  EXPECT_NE(held->warnings[0].find("held at 0"), std::string::npos) << held->warnings[0];

  // Every 50th corner 4 px off (the spline's wide start gate lets them in): the pass after the
  // solve leaves them out and the estimate stays where the clean one is.
  RecordingDetections bad = det;
  int moved = 0;
  for (auto& cam : bad.views) {
    for (TargetObservation& v : cam) {
      for (size_t j = 0; j < v.corners.size(); j += 50) v.corners[j].x() += 4.0, ++moved;
    }
  }
  o.estimate_time_offset = true;
  o.corner_sigma_px = 1.0;
  Result<ImuCalibrationResult> clean = CalibrateImu(t, det, truth.models, truth.T_cam_cam0, imu, *rig->imu, o);
  Result<ImuCalibrationResult> dirty = CalibrateImu(t, bad, truth.models, truth.T_cam_cam0, imu, *rig->imu, o);
  ASSERT_TRUE(clean.ok() && dirty.ok());
  std::cout << moved << " corners moved; outliers left out: " << dirty->outlier_corners << " (clean: " << clean->outlier_corners << ")\n";
  EXPECT_GT(dirty->outlier_corners, clean->outlier_corners);
  EXPECT_GT(dirty->before.corner_px.max, 3.0);
  EXPECT_LT(dirty->after.corner_px.max, 1.0);  // None of the moved ones is left in.
  const SE3 diff = clean->T_cam0_imu.Inverse() * dirty->T_cam0_imu;
  EXPECT_LT(1e3 * diff.translation().norm(), 0.5);
  EXPECT_LT(testing::RotationDeg(diff), 0.02);
}

TEST(ImuCalibration, UncorrelatedImuIsAClearError) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  std::vector<formats::ImuSample> imu;
  const RecordingDetections det = testing::ProjectedRecording(*rig, t, 12.0, 0.1, 5, &imu);
  for (formats::ImuSample& s : imu) s.gyro = Eigen::Vector3d(0.01, 0, 0) * std::sin(s.t_ns * 1e-9 * 37.0);  // Another IMU's motion.
  const testing::TrueCameras truth = testing::TrueCamerasOf(*rig);
  Result<ImuCalibrationResult> r = CalibrateImu(t, det, truth.models, truth.T_cam_cam0, imu, *rig->imu);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("do not correlate"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace omni::calibration
