#include "omni/calibration/error_stats.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace omni::calibration {

ErrorStats ErrorStatsOf(std::vector<double> lengths) {
  ErrorStats s;
  s.count = static_cast<int>(lengths.size());
  if (lengths.empty()) return s;
  double sum = 0, sum2 = 0;
  for (double x : lengths) sum += x, sum2 += x * x, s.max = std::max(s.max, x);
  s.mean = sum / s.count;
  s.rms = std::sqrt(sum2 / s.count);
  s.median = Median(std::move(lengths), 0);
  return s;
}

double Median(std::vector<double> v, double if_empty) {
  if (v.empty()) return if_empty;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::string ErrorStats::Brief(int decimals) const {
  return fmt::format("rms {:.{}f} median {:.{}f} max {:.{}f} (n {})", rms, decimals, median, decimals, max, decimals, count);
}

}  // namespace omni::calibration
