#pragma once
// The IMU as the recorder receives it over a serial line: MAVLink 2 HIGHRES_IMU from a PX4 flight
// controller (with TIMESYNC round trips), or the raw-IMU packets of OmniKit's firmware protocol.
// Device time is mapped to host time by a drift-aware fit (ClockFit): the midpoints of TIMESYNC
// round trips near the fastest where the device answers them, else the lower envelope of the
// one-way reception times (which keeps the link's minimum latency, typically 0.1-0.5 ms, as an
// offset). Mapped stamps never step: a change of the fit is slewed in at most 2% of each sample
// interval (a 1 ms correction takes 100 ms at 500 Hz), so the host intervals stay within 2% of
// the device's. Both stamps are kept. Read the port promptly: a reply that waits in a buffer has a
// long round trip and is not used.
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "omni/recorder/clock_sync.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"
#include "omnikit/wire.h"

namespace omni::recorder {

enum class LinkProtocol { kMavlink, kOmnikit };

struct LinkImuSample {
  int64_t host_ns = 0;    // Mapped to the host clock.
  int64_t device_ns = 0;  // As the device stamped it.
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero(), accel = Eigen::Vector3d::Zero();
};

// IMU samples missing between two stamps `gap_ns` apart at `period_ns`: a gap of k periods
// (more than 1.5) misses k - 1.
inline uint64_t SamplesMissing(int64_t gap_ns, int64_t period_ns) {
  if (period_ns <= 0 || 2 * gap_ns <= 3 * period_ns) return 0;
  return static_cast<uint64_t>(std::llround(static_cast<double>(gap_ns) / period_ns)) - 1;
}

struct ImuLinkStats {
  uint64_t samples = 0, timesync_replies = 0;
  uint64_t crc_errors = 0, bytes_skipped = 0;
  uint64_t lost = 0;              // IMU samples missing: device-time gaps of k periods count k - 1 (needs the rate).
  uint64_t link_frames_lost = 0;  // Sequence gaps: OmniKit per type (IMU), MAVLink over the IMU sender's frames.
  uint64_t not_monotonic = 0;   // Samples whose device time did not advance: dropped.
  uint64_t triggers = 0, triggers_unmapped = 0;
};

class ImuLink {
 public:
  // imu_rate_hz: the sensor's nominal rate, for counting lost samples (0: not counted).
  explicit ImuLink(LinkProtocol protocol, double clock_window_s = 30.0, double imu_rate_hz = 0.0);
  // Bytes received at host time recv_ns; complete samples are appended (the first ones wait
  // until the clock mapping has two pairs).
  // The OmniKit protocol's trigger packets (the MCU's edges) go to *triggers, mapped to the host
  // clock (none before the mapping exists; edges then are counted in stats().triggers_unmapped).
  void Feed(const uint8_t* data, size_t n, int64_t recv_ns, std::vector<LinkImuSample>* out,
            std::vector<TriggerEdge>* triggers = nullptr);
  // A TIMESYNC request to send at host time host_ns (MAVLink only).
  std::vector<uint8_t> TimesyncRequest(int64_t host_ns, uint8_t seq, uint8_t sysid = 1, uint8_t compid = 191) const;
  const ImuLinkStats& stats() const { return stats_; }
  double drift_ppm();

 private:
  void Emit(int64_t device_ns, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel, int64_t recv_ns, std::vector<LinkImuSample>* out);
  LinkProtocol protocol_;
  MavlinkParser mavlink_;
  omk_decoder omk_{};
  omk_seq_tracker imu_seq_{};
  int mav_seq_started_ = 0;
  uint8_t mav_last_seq_ = 0, mav_sysid_ = 0, mav_compid_ = 0;
  ClockFit one_way_, round_trip_;
  int64_t last_device_ns_ = INT64_MIN;
  int64_t period_ns_ = 0;
  int64_t last_out_device_ns_ = INT64_MIN, last_out_host_ns_ = 0;
  int64_t Slew(int64_t device_ns, int64_t mapped_ns);
  ClockFit& Fit();  // Round trips once there are two, else the one-way envelope.
  int64_t min_rtt_ns_ = INT64_MAX;
  std::vector<LinkImuSample> waiting_;  // Before the mapping exists.
  ImuLinkStats stats_;
};

}  // namespace omni::recorder
