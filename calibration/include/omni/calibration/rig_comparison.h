#pragma once
// Two calibrations of one rig side by side (`omni calib compare`, the calibration's tests against
// the simulator's truth): per camera how far their projections are apart and how their
// extrinsics and time shifts differ.

#include <Eigen/Core>

#include <cmath>
#include <string>
#include <vector>

#include "omni/core/camera.h"
#include "omni/core/rig.h"
#include "omni/core/status.h"

namespace omni::calibration {

// How far apart two calibrations of one rig are, one line per camera: projection difference
// (rms and max over `max_angle_rad` of the reference's field of view, at the reference's
// resolution), T_cn_cnm1 and T_cam_imu differences (mm, deg), time shift difference (ms).
Result<std::string> CompareRigs(const Rig& reference, const Rig& other, double max_angle_rad = M_PI);

// The same figures, one entry per camera (`omni calib compare --json` and its thresholds). A
// figure that the two rigs do not both have (no T_cam_imu, the first camera's chain) is NaN.
struct CameraComparison {
  int camera = 0;
  double projection_rms_px = 0, projection_max_px = 0;
  double chain_mm = NAN, chain_deg = NAN;  // T_cn_cnm1.
  double imu_mm = NAN, imu_deg = NAN;      // T_cam_imu.
  double time_shift_ms = NAN;              // timeshift_cam_imu, other - reference.
};
struct RigComparison {
  std::vector<CameraComparison> cameras;
  std::string ToText() const;
  // {"cameras": [{"camera", "projection_rms_px", ...}]}, NaN as null.
  std::string ToJson() const;
};
Result<RigComparison> CompareRigCalibrations(const Rig& reference, const Rig& other, double max_angle_rad = M_PI);

// The largest difference (pixels) between two models' projections of the rays behind a grid of
// pixels (every `step` px) of `reference`'s image that `reference` unprojects (at most
// `max_angle_rad` off its axis) and both project back inside the image: how far apart two
// calibrations of one camera are. *rms receives the rms difference and *where the pixel of the largest.
double MaxProjectionDifference(const CameraModel& reference, const CameraModel& other, int step = 8, double* rms = nullptr, Eigen::Vector2d* where = nullptr,
                               double max_angle_rad = M_PI);

}  // namespace omni::calibration
