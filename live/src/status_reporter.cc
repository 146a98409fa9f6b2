// StatusReporter: the status line each second (rates, latencies, queues, CPU, memory, warnings).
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
#include "omni/formats/scene_messages.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"

namespace omni::live::internal {
namespace {

using recorder::HostNowNs;

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

double RssMb() {
  long pages = 0, rss = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &rss) != 2) rss = 0;
    std::fclose(f);
  }
  return rss * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1e6;
}

}  // namespace

// --- StatusReporter ---

void StatusReporter::Start(int64_t wall0) {
  thread_ = std::thread([this, wall0] { Run(wall0); });
}

void StatusReporter::Stop() {
  finished_ = true;
  if (thread_.joinable()) thread_.join();
}

void StatusReporter::SetCapture(const recorder::RecordStatus& st) {
  {
    std::lock_guard<std::mutex> l(mu_);
    capture_line_ = st.Figures();  // The live line has its own clock; the warnings go with the live ones.
  }
  for (const std::string& w : st.warnings) warnings_->Add("capture: " + w);
}

void StatusReporter::Run(int64_t wall0) {
  int64_t last = wall0;
  double cpu_last = CpuSeconds();
  const int64_t period = static_cast<int64_t>(o_.status_interval_s * 1e9);
  while (!finished_) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (o_.stop && o_.stop->load()) stop_capture_ = true;
    const int64_t now = HostNowNs();
    if (now - last < period) continue;
    const double dt = (now - last) * 1e-9;
    const double cpu = CpuSeconds();
    LiveStatus st = Collect(now, dt);
    st.elapsed_s = (now - wall0) * 1e-9;
    st.cpu_percent = 100 * (cpu - cpu_last) / dt;
    st.rss_mb = RssMb();
    cpu_last = cpu, last = now;
    if (failure_->failed()) stop_capture_ = true;
    if (on_status_) on_status_(st);
  }
}

LiveStatus StatusReporter::Collect(int64_t /*now*/, double dt) {
  LiveStatus st;
  const VioStage::Figures v = vio_->TakeFigures();
  st.vio_hz = (v.frames - vio_last_) / dt, vio_last_ = v.frames;
  st.vio_latency = v.latency, st.track_latency = v.track, st.window_latency = v.window;
  st.vio_queue = v.queue;
  if (depth_) {
    const DepthStage::Figures d = depth_->TakeFigures();
    st.depth_hz = (d.frames - depth_last_) / dt, depth_last_ = d.frames;
    st.depth_latency = d.latency;
    st.depth_dropped = d.dropped;
  }
  const uint64_t sent = odometry_->sent();
  st.odometry_hz = (sent - odometry_last_) / dt, odometry_last_ = sent;
  {
    std::lock_guard<std::mutex> l(mu_);
    st.capture = capture_line_;
  }
  st.warnings = warnings_->Take();
  if (v.dropped > dropped_reported_) {
    st.warnings.push_back(fmt::format("vio: {} frame sets dropped, its queue full ({} sets behind)", v.dropped - dropped_reported_, o_.max_vio_queue_frames));
    dropped_reported_ = v.dropped;
  }
  return st;
}

formats::ros2::DiagnosticArray LiveDiagnostics(const LiveStatus& st, int64_t t_ns) {
  std::vector<formats::ros2::KeyValue> v = {
      {"elapsed_s", fmt::format("{:.1f}", st.elapsed_s)},
      {"vio_hz", fmt::format("{:.1f}", st.vio_hz)},
      {"vio_latency_p50_ms", fmt::format("{:.1f}", st.vio_latency.p50_ms)},
      {"vio_latency_p99_ms", fmt::format("{:.1f}", st.vio_latency.p99_ms)},
      {"vio_queue", std::to_string(st.vio_queue)},
      {"depth_hz", fmt::format("{:.1f}", st.depth_hz)},
      {"depth_latency_p99_ms", fmt::format("{:.1f}", st.depth_latency.p99_ms)},
      {"depth_dropped", std::to_string(st.depth_dropped)},
      {"odometry_hz", fmt::format("{:.1f}", st.odometry_hz)},
      {"cpu_percent", fmt::format("{:.0f}", st.cpu_percent)},
      {"rss_mb", fmt::format("{:.0f}", st.rss_mb)},
  };
  if (!st.capture.empty()) v.push_back({"capture", st.capture});
  return formats::Diagnostics(t_ns, "omni live", st.warnings, std::move(v));
}

}  // namespace omni::live::internal
