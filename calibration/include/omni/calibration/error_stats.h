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

// The median of `values` (the upper one of an even count); `if_empty` where there are none.
double Median(std::vector<double> values, double if_empty);

}  // namespace omni::calibration
