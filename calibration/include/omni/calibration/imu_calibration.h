#pragma once
// Cameras-to-IMU calibration from a recording of a static target (Kalibr's approach, in C++):
//   1. the rig's motion from the target poses the cameras see (camera 0's frame);
//   2. the time offset by cross-correlating the angular speeds of the cameras and the gyroscope;
//   3. the rotation camera 0 <- IMU by aligning the angular velocities (Horn's method);
//   4. one joint estimate of T_cam0_imu, the time offset, gravity in the target frame and the
//      IMU biases, against a continuous-time trajectory of the IMU (a uniform cubic B-spline:
//      cumulative on SO(3), standard on R^3) fitted at the same time to the cameras' target corners
//      and to every gyroscope and accelerometer sample, weighted by the Kalibr IMU noise figures.
// Every camera moves with camera 0 (the extrinsics stage's T_cam_cam0), so all of them constrain
// the one T_cam0_imu.

#include <Eigen/Core>

#include <string>
#include <vector>

#include "omni/calibration/detections.h"
#include "omni/calibration/error_stats.h"
#include "omni/calibration/target.h"
#include "omni/core/camera.h"
#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::calibration {

struct ImuCalibrationOptions {
  double max_time_offset_s = 0.2;  // Search range of the cross-correlation, either way.
  double knot_spacing_s = 0.05;    // Of the B-spline.
  // Frame sets used in the joint estimate per second; 0: half the detections' frame-set rate (10 Hz
  // of a 20 Hz recording).
  double camera_rate_hz = 0;
  // false: the time offset held at 0 (Kalibr's --no-time-calibration); the cross-correlation's
  // figure is still reported, and a warning where it is far from 0.
  bool estimate_time_offset = true;
  // After the solve, corners farther off than this (or 6 x the median corner error, if more) are
  // left out and the estimate solved again (OutlierCornerLimit, intrinsics.h).
  double outlier_corner_px = 1.0;
  double huber_px = 1.0;
  // A corner's noise (px): its residual's weight against the IMU's (Kalibr's --reprojection-sigma,
  // 1 px by default there too); the covariance is under this weighting.
  double corner_sigma_px = 1.0;
  int max_iterations = 40;
  int threads = 2;
  Status Validate() const;
};

struct ImuCalibrationResult {
  SE3 T_cam0_imu;                         // Camera 0 from the IMU (Kalibr's T_cam_imu of cam0).
  double time_offset_s = 0;               // t_imu = t_cam + offset (Kalibr's timeshift_cam_imu).
  double initial_time_offset_s = 0;       // From the cross-correlation.
  double initial_rotation_error_deg = 0;  // Of the gyro alignment against the final rotation.
  Eigen::Vector3d gravity_target = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero(), accel_bias = Eigen::Vector3d::Zero();
  double reprojection_rms_px = 0;
  double gyro_rms = 0, accel_rms = 0;  // rad/s, m/s^2.
  int frame_sets = 0, imu_samples = 0;
  double frame_interval_s = 0;  // Of the detections (their median spacing), which the windows and gaps scale with.
  // The errors of each kind (corner px, gyro rad/s, accel m/s^2) at the start and at the end.
  struct Errors {
    ErrorStats corner_px, gyro, accel;
  };
  Errors before, after;
  int outlier_corners = 0;  // Left out after the first solve.
  // Standard deviations from the estimate's covariance (Ceres, at the solution, under the solve's
  // weights: the IMU noise file's densities and corner_sigma_px per corner), in camera 0's
  // frame; false where the covariance could not be computed (a rank-deficient problem).
  bool has_covariance = false;
  Eigen::Vector3d translation_std_m = Eigen::Vector3d::Zero(), rotation_std_deg = Eigen::Vector3d::Zero();
  double time_offset_std_s = 0;  // 0 where the offset was held.
  std::vector<std::string> warnings;
  std::string BriefReport() const;
};

// `models` and `T_cam_cam0` per entry of detections.cameras (the first is camera 0 of the rig frame).
Result<ImuCalibrationResult> CalibrateImu(const CalibrationTarget& target, const RecordingDetections& detections, const std::vector<const CameraModel*>& models,
                                          const std::vector<SE3>& T_cam_cam0, const std::vector<formats::ImuSample>& imu, const ImuNoise& noise,
                                          const ImuCalibrationOptions& options = {});

}  // namespace omni::calibration
