#pragma once
// Flight-controller (or MCU) time -> host time, drift-aware. Pairs (device time, host time at
// reception) carry a positive, variable transport latency; the fit is a line through their lower
// envelope over a sliding window: least squares, then refits on the pairs at or below the line
// (the least delayed), so offset and drift (ppm) follow the fastest arrivals. TIMESYNC round
// trips give pairs at the round trip's midpoint (AddRoundTrip).
#include <cstdint>
#include <deque>
#include <optional>

namespace omni::recorder {

class ClockFit {
 public:
  explicit ClockFit(double window_s = 30.0) : window_ns_(static_cast<int64_t>(window_s * 1e9)) {}
  void Add(int64_t device_ns, int64_t host_ns);
  // A TIMESYNC exchange: sent at host_send_ns, answered with device_ns, received at host_recv_ns.
  void AddRoundTrip(int64_t host_send_ns, int64_t device_ns, int64_t host_recv_ns);
  // Host time of a device time; nothing before two pairs.
  std::optional<int64_t> Map(int64_t device_ns);
  // Drift of the device clock against the host's, parts per million (host per device - 1).
  double drift_ppm();
  size_t size() const { return pairs_.size(); }

 private:
  void Fit();
  struct Pair {
    int64_t device, host;
  };
  int64_t window_ns_;
  std::deque<Pair> pairs_;
  bool dirty_ = true;
  int64_t ref_device_ = 0;
  double offset_ = 0, slope_ = 1;  // host = ref_host + offset + slope * (device - ref_device).
  int64_t ref_host_ = 0;
};

}  // namespace omni::recorder
