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
