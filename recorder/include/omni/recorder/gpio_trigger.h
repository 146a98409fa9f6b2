#pragma once
// The camera trigger on a GPIO line through libgpiod 1.6 (the GPIO character device):
// - output: the host generates the pulse train itself (TriggerGrid: rate_hz, pulse_us high) and
//   stamps each rising edge as it sets the line;
// - input: an external trigger (flight controller or MCU) drives the line; its rising edges are
//   stamped by the kernel (CLOCK_MONOTONIC since Linux 5.7, the clock of the V4L2 stamps).
// The output loop is an ordinary thread: expect ~50-100 us of jitter without a real-time kernel.
#include <atomic>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "omni/recorder/sources.h"

struct gpiod_chip;
struct gpiod_line;

namespace omni::recorder {

// record.yaml's `trigger` (with its source, which sets the mode).
struct GpioTriggerOptions {
  enum class Mode { kOutput, kInput };
  Mode mode = Mode::kOutput;
  std::string chip = "gpiochip0";  // Name, path (/dev/gpiochip0), label or number.
  int line = 0;                    // Line offset on the chip.
  bool active_low = false;         // The camera's trigger input is inverted.
  double rate_hz = 20.0;           // Pulse rate (input: expected, to count missed edges).
  double pulse_us = 1000.0;        // Output: pulse width.
  template <typename V>
  void VisitFields(V& v) {
    v.Field("chip", &chip, "GPIO chip: name, path, label or number");
    v.Field("line", &line, "GPIO line offset");
    v.Field("active_low", &active_low, "the trigger line is inverted");
    v.Field("rate_hz", &rate_hz, "trigger rate, Hz (gpio-in: expected, to count missed edges)");
    v.Field("pulse_us", &pulse_us, "gpio-out pulse width, us");
  }
  Status Validate() const;
};

class GpioTrigger : public TriggerSource {
 public:
  // Opens the chip and requests the line (errors name the chip and line, and who holds it).
  static Result<std::unique_ptr<GpioTrigger>> Open(const GpioTriggerOptions& options);
  ~GpioTrigger() override;
  Status Start() override;
  Status Wait(int timeout_ms, std::vector<TriggerEdge>* out) override;
  void Stop() override;
  std::string Describe() const override;

 private:
  explicit GpioTrigger(const GpioTriggerOptions& o) : o_(o) {}
  void RunOutput();
  GpioTriggerOptions o_;
  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<TriggerEdge> edges_;
  std::string error_;
  uint32_t count_ = 0;
  int64_t last_edge_ns_ = -1;
};

// `omni devices`: GPIO chips and their lines.
struct GpioChipInfo {
  std::string name, label, path;
  std::vector<std::string> lines;  // "17 'GPIO17' input" / "... output, used by 'omni-trigger'".
};
std::vector<GpioChipInfo> ListGpioChips();

}  // namespace omni::recorder
