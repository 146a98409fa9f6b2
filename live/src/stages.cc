// The stages' shared parts: latency windows, the failure latch, the warning board (each stage in its own file).
#include "stages.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"

namespace omni::live::internal {
namespace {

using recorder::HostNowNs;

LatencyStats Percentiles(std::vector<double> v) {
  LatencyStats s;
  s.count = v.size();
  if (!v.empty()) {
    std::sort(v.begin(), v.end());
    const auto at = [&](double q) { return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))]; };
    s.p50_ms = at(0.5), s.p99_ms = at(0.99), s.max_ms = v.back();
  }
  return s;
}

}  // namespace

// --- Latencies, FailureLatch, WarningBoard ---

void Latencies::Add(double ms) {
  window_.push_back(ms);
  all_.push_back(ms);
}

LatencyStats Latencies::Window() {
  LatencyStats s = Percentiles(window_);
  window_.clear();
  return s;
}

LatencyStats Latencies::All() const { return Percentiles(all_); }

void FailureLatch::Set(const Status& s, const std::string& stage) {
  if (s.ok()) return;
  {
    std::lock_guard<std::mutex> l(mu_);
    if (failed_) return;
    first_ = stage.empty() ? s : s.WithContext(stage);
    failed_ = true;
  }
  for (const auto& [mu, cv] : wakers_) {
    std::lock_guard<std::mutex> l(*mu);  // The waiter checks failed() under it: no lost wake-up.
    cv->notify_all();
  }
}

Status FailureLatch::status() const {
  std::lock_guard<std::mutex> l(mu_);
  return first_;
}

void FailureLatch::WakeOnFailure(std::mutex* mu, std::condition_variable* cv) { wakers_.push_back({mu, cv}); }

void WarningBoard::Add(std::string w) {
  std::lock_guard<std::mutex> l(mu_);
  warnings_.push_back(std::move(w));
}

std::vector<std::string> WarningBoard::Take() {
  std::lock_guard<std::mutex> l(mu_);
  std::vector<std::string> w;
  w.swap(warnings_);
  return w;
}

}  // namespace omni::live::internal
