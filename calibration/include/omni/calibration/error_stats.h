#pragma once
// The error figures the calibration reports before and after each joint solve (Kalibr prints the
// same): per kind of residual (pixels of a target corner, rad/s of a gyroscope sample, m/s^2 of
// an accelerometer sample) the count and the rms, mean, median and largest of the residuals'
// lengths, in the residual's own unit (unweighted).

#include <string>
#include <vector>

namespace omni::calibration {

struct ErrorStats {
  int count = 0;
  double rms = 0, mean = 0, median = 0, max = 0;
  std::string Brief(int decimals) const;  // "rms 0.052 median 0.041 max 0.41 (n 1234)".
};

// The figures of these lengths (all zero for none).
ErrorStats ErrorStatsOf(std::vector<double> lengths);

// A view needs this many corners for a target pose the later stages use (intrinsics, extrinsics,
// camera-IMU, the report).
inline constexpr int kMinPoseCorners = 12;

}  // namespace omni::calibration
