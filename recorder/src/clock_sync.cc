#include "omni/recorder/clock_sync.h"

#include <algorithm>
#include <vector>

namespace omni::recorder {

void ClockFit::Add(int64_t device_ns, int64_t host_ns) {
  pairs_.push_back({device_ns, host_ns});
  while (!pairs_.empty() && pairs_.back().device - pairs_.front().device > window_ns_) pairs_.pop_front();
  dirty_ = true;
}

void ClockFit::AddRoundTrip(int64_t host_send_ns, int64_t device_ns, int64_t host_recv_ns) {
  // Symmetric latency: the device read its clock at the round trip's midpoint. The lower
  // envelope then picks the shortest round trips.
  Add(device_ns, host_send_ns + (host_recv_ns - host_send_ns) / 2);
}

void ClockFit::Fit() {
  dirty_ = false;
  if (pairs_.size() < 2) return;
  ref_device_ = pairs_.front().device;
  ref_host_ = pairs_.front().host;
  std::vector<char> use(pairs_.size(), 1);
  for (int iter = 0; iter < 6; ++iter) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0;
    for (size_t i = 0; i < pairs_.size(); ++i) {
      if (!use[i]) continue;
      const double x = static_cast<double>(pairs_[i].device - ref_device_) * 1e-9, y = static_cast<double>(pairs_[i].host - ref_host_) * 1e-9;
      sx += x, sy += y, sxx += x * x, sxy += x * y, n += 1;
    }
    const double den = n * sxx - sx * sx;
    if (n < 2 || den <= 0) {
      if (iter == 0) slope_ = 1, offset_ = n > 0 ? sy / n - sx / n : 0;
      break;
    }
    slope_ = (n * sxy - sx * sy) / den;
    offset_ = (sy - slope_ * sx) / n;
    // Keep the pairs at or below the line: the least delayed ones.
    size_t kept = 0;
    for (size_t i = 0; i < pairs_.size(); ++i) {
      const double x = static_cast<double>(pairs_[i].device - ref_device_) * 1e-9, y = static_cast<double>(pairs_[i].host - ref_host_) * 1e-9;
      use[i] = (y - (offset_ + slope_ * x)) <= 0;
      kept += use[i];
    }
    if (kept < 20) break;  // Enough pairs left for the line.
  }
}

std::optional<int64_t> ClockFit::Map(int64_t device_ns) {
  if (dirty_) Fit();
  if (pairs_.size() < 2) return std::nullopt;
  const double x = static_cast<double>(device_ns - ref_device_) * 1e-9;
  return ref_host_ + static_cast<int64_t>((offset_ + slope_ * x) * 1e9);
}

double ClockFit::drift_ppm() {
  if (dirty_) Fit();
  return (slope_ - 1.0) * 1e6;
}

}  // namespace omni::recorder
