#pragma once
// What the recorder captures from, behind interfaces so that tests and bench set-ups replace the
// hardware: cameras (V4L2, or a log replayed as fake cameras) and the trigger (a GPIO line driven
// or watched through libgpiod, or the replay's own timer). Every host time is CLOCK_MONOTONIC
// (the clock V4L2 and the GPIO character device stamp with), in ns.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::recorder {

// CLOCK_MONOTONIC now, ns.
int64_t HostNowNs();
// Sleeps until CLOCK_MONOTONIC reaches t_ns (absolute, so late wake-ups do not accumulate).
void SleepUntilNs(int64_t t_ns);

struct CameraFrame {
  int camera = 0;
  int64_t stamp_ns = 0;    // Host clock, mid-exposure.
  uint32_t sequence = 0;   // The driver's frame counter (gaps are drops).
  formats::CameraImage image;
};

struct CameraSourceStats {
  std::vector<uint64_t> frames;        // Per camera: frames delivered.
  std::vector<uint64_t> error_frames;  // Per camera: frames the driver flagged bad, discarded.
};

class CameraSource {
 public:
  virtual ~CameraSource() = default;
  virtual int num_cameras() const = 0;
  // Starts streaming (buffers queued, capture on).
  virtual Status Start() = 0;
  // Waits at most timeout_ms for frames of any camera and appends every frame ready. An error
  // means the source cannot go on (a camera that merely stops delivering is not an error).
  virtual Status Wait(int timeout_ms, std::vector<CameraFrame>* out) = 0;
  virtual void Stop() = 0;
  virtual CameraSourceStats stats() const = 0;
  // One line per camera for the log's metadata ("/dev/video0 1280x800 GREY ...").
  virtual std::vector<std::string> Describe() const = 0;
};

struct TriggerEdge {
  int64_t stamp_ns = 0;  // Host clock: the rising edge that starts the exposure.
  uint32_t count = 0;    // Edge counter (gaps are missed triggers).
};

class TriggerSource {
 public:
  virtual ~TriggerSource() = default;
  virtual Status Start() = 0;
  // Waits at most timeout_ms and appends the edges seen since the last call.
  virtual Status Wait(int timeout_ms, std::vector<TriggerEdge>* out) = 0;
  virtual void Stop() = 0;
  virtual std::string Describe() const = 0;
};

// An IMU that hands over decoded samples stamped on the host clock (the replay rig; the serial
// flight-controller link is decoded by the recorder itself, see ImuLink).
class ImuSource {
 public:
  virtual ~ImuSource() = default;
  virtual Status Start() = 0;
  // Waits at most timeout_ms and appends the samples that came since the last call.
  virtual Status Wait(int timeout_ms, std::vector<formats::ImuSample>* out) = 0;
  virtual void Stop() = 0;
  virtual std::string Describe() const = 0;
};

}  // namespace omni::recorder

#include <atomic>

#include "omnikit/wire.h"

namespace omni::recorder {

// A trigger grid on the host clock, driven by the firmware's scheduler (omk_trigger_scheduler:
// pulses at start + k * period; a wake-up later than a quarter period skips that pulse, counted,
// rather than crowding the next): sleeps to each rising edge and then to its falling edge. Used
// by the GPIO output trigger.
class TriggerGrid {
 public:
  TriggerGrid(double rate_hz, double pulse_us, int64_t start_ns);
  // Sleeps to the next rising edge (false when *stop turned true first); *edge gets its stamp
  // (taken after `rise`, which sets the output) and its index on the grid.
  template <typename Rise>
  bool NextRise(const std::atomic<bool>& stop, TriggerEdge* edge, Rise rise);
  // Sleeps to the end of the current pulse.
  void SleepToFall();
  uint32_t missed() const { return s_.missed; }

 private:
  omk_trigger_scheduler s_{};
};

template <typename Rise>
bool TriggerGrid::NextRise(const std::atomic<bool>& stop, TriggerEdge* edge, Rise rise) {
  for (;;) {
    const uint64_t due = s_.start_us + static_cast<uint64_t>(s_.next_k) * s_.period_us;
    // Sleep in slices so that a stop request is seen within 50 ms.
    for (uint64_t now = static_cast<uint64_t>(HostNowNs() / 1000); now < due; now = static_cast<uint64_t>(HostNowNs() / 1000)) {
      if (stop.load()) return false;
      SleepUntilNs(static_cast<int64_t>(std::min<uint64_t>(due, now + 50'000)) * 1000);
    }
    if (stop.load()) return false;
    omk_trigger m{};
    if (!omk_trigger_poll(&s_, static_cast<uint64_t>(HostNowNs() / 1000), &m)) continue;  // Woke too late: skipped.
    rise();
    edge->stamp_ns = HostNowNs();
    edge->count = m.count;
    return true;
  }
}

}  // namespace omni::recorder
