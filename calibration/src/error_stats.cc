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
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  s.median = lengths[lengths.size() / 2];
  return s;
}

std::string ErrorStats::Brief(int decimals) const {
  return fmt::format("rms {:.{}f} median {:.{}f} max {:.{}f} (n {})", rms, decimals, median, decimals, max, decimals, count);
}

}  // namespace omni::calibration
