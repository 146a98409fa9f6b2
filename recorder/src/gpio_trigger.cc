#include "omni/recorder/gpio_trigger.h"

#include <gpiod.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include <fmt/format.h>

namespace omni::recorder {

constexpr const char* kConsumer = "omni-trigger";

Status GpioTriggerOptions::Validate() const {
  if (chip.empty()) return InvalidArgumentError("trigger.chip: empty");
  if (line < 0) return InvalidArgumentError(fmt::format("trigger.line: {} (must be >= 0)", line));
  if (mode == Mode::kOutput) {
    if (rate_hz <= 0 || rate_hz > 1000) return InvalidArgumentError(fmt::format("trigger.rate_hz: {} (0 to 1000)", rate_hz));
    if (pulse_us <= 0 || pulse_us >= 1e6 / rate_hz) return InvalidArgumentError(fmt::format("trigger.pulse_us: {} (must be shorter than the period)", pulse_us));
  }
  return Status::Ok();
}

Result<std::unique_ptr<GpioTrigger>> GpioTrigger::Open(const GpioTriggerOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::unique_ptr<GpioTrigger> t(new GpioTrigger(o));
  t->chip_ = gpiod_chip_open_lookup(o.chip.c_str());
  if (!t->chip_) return IoError(fmt::format("trigger: cannot open GPIO chip '{}': {} (see omni devices)", o.chip, std::strerror(errno)));
  t->line_ = gpiod_chip_get_line(t->chip_, static_cast<unsigned>(o.line));
  if (!t->line_) {
    return InvalidArgumentError(fmt::format("trigger: GPIO chip '{}' has no line {} ({} lines)", o.chip, o.line, gpiod_chip_num_lines(t->chip_)));
  }
  gpiod_line_request_config cfg{};
  cfg.consumer = kConsumer;
  cfg.request_type = o.mode == GpioTriggerOptions::Mode::kOutput ? GPIOD_LINE_REQUEST_DIRECTION_OUTPUT : GPIOD_LINE_REQUEST_EVENT_RISING_EDGE;
  cfg.flags = o.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  if (gpiod_line_request(t->line_, &cfg, 0) != 0) {
    const char* holder = gpiod_line_consumer(t->line_);
    return IoError(fmt::format("trigger: cannot request {} line {}: {}{}", o.chip, o.line, std::strerror(errno),
                               holder ? fmt::format(" (held by '{}')", holder) : std::string()));
  }
  return t;
}

GpioTrigger::~GpioTrigger() {
  Stop();
  if (line_) gpiod_line_release(line_);
  if (chip_) gpiod_chip_close(chip_);
}

Status GpioTrigger::Start() {
  if (o_.mode == GpioTriggerOptions::Mode::kOutput) {
    stop_ = false;
    thread_ = std::thread([this] { RunOutput(); });
  }
  return Status::Ok();
}

void GpioTrigger::RunOutput() {
  // The first pulse 100 ms from now, so the cameras are streaming when it comes.
  TriggerGrid grid(o_.rate_hz, o_.pulse_us, HostNowNs() + 100'000'000);
  TriggerEdge e;
  while (grid.NextRise(stop_, &e, [&] { gpiod_line_set_value(line_, 1); })) {
    {
      std::lock_guard<std::mutex> l(mu_);
      edges_.push_back(e);
    }
    cv_.notify_all();
    grid.SleepToFall();
    if (gpiod_line_set_value(line_, 0) != 0) {
      std::lock_guard<std::mutex> l(mu_);
      error_ = fmt::format("trigger: setting {} line {} failed: {}", o_.chip, o_.line, std::strerror(errno));
      break;
    }
  }
  gpiod_line_set_value(line_, 0);
}

Status GpioTrigger::Wait(int timeout_ms, std::vector<TriggerEdge>* out) {
  if (o_.mode == GpioTriggerOptions::Mode::kOutput) {
    std::unique_lock<std::mutex> l(mu_);
    cv_.wait_for(l, std::chrono::milliseconds(timeout_ms), [&] { return !edges_.empty() || !error_.empty(); });
    if (!error_.empty()) return IoError(error_);
    out->insert(out->end(), edges_.begin(), edges_.end());
    edges_.clear();
    return Status::Ok();
  }
  timespec to{timeout_ms / 1000, (timeout_ms % 1000) * 1'000'000L};
  for (;;) {
    const int r = gpiod_line_event_wait(line_, &to);
    if (r < 0) return IoError(fmt::format("trigger: waiting for edges on {} line {}: {}", o_.chip, o_.line, std::strerror(errno)));
    if (r == 0) return Status::Ok();
    gpiod_line_event ev{};
    if (gpiod_line_event_read(line_, &ev) != 0) return IoError(fmt::format("trigger: reading an edge on {} line {}: {}", o_.chip, o_.line, std::strerror(errno)));
    if (ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE) {
      // The line carries no counter: an interval of k periods means k - 1 edges were missed.
      const int64_t t = static_cast<int64_t>(ev.ts.tv_sec) * 1'000'000'000 + ev.ts.tv_nsec;
      if (last_edge_ns_ >= 0) count_ += static_cast<uint32_t>(std::max<int64_t>(1, std::llround((t - last_edge_ns_) * o_.rate_hz * 1e-9)));
      last_edge_ns_ = t;
      out->push_back({t, count_});
    }
    to = {0, 0};  // Drain what is already there, then return.
  }
}

void GpioTrigger::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

std::string GpioTrigger::Describe() const {
  return o_.mode == GpioTriggerOptions::Mode::kOutput
             ? fmt::format("GPIO output {} line {}: {} Hz, {} us pulses{}", o_.chip, o_.line, o_.rate_hz, o_.pulse_us, o_.active_low ? ", active low" : "")
             : fmt::format("GPIO input {} line {}: rising edges{}", o_.chip, o_.line, o_.active_low ? " (active low)" : "");
}

std::vector<GpioChipInfo> ListGpioChips() {
  std::vector<GpioChipInfo> out;
  gpiod_chip_iter* it = gpiod_chip_iter_new();
  if (!it) return out;
  gpiod_chip* chip;
  gpiod_foreach_chip(it, chip) {
    GpioChipInfo c;
    c.name = gpiod_chip_name(chip);
    c.label = gpiod_chip_label(chip);
    c.path = "/dev/" + c.name;
    const unsigned n = gpiod_chip_num_lines(chip);
    for (unsigned i = 0; i < n; ++i) {
      gpiod_line* line = gpiod_chip_get_line(chip, i);
      if (!line) continue;
      const char* name = gpiod_line_name(line);
      const char* consumer = gpiod_line_consumer(line);
      c.lines.push_back(fmt::format("{} '{}' {}{}", i, name ? name : "", gpiod_line_direction(line) == GPIOD_LINE_DIRECTION_OUTPUT ? "output" : "input",
                                    gpiod_line_is_used(line) ? fmt::format(", used by '{}'", consumer ? consumer : "?") : std::string()));
    }
    out.push_back(std::move(c));
  }
  gpiod_chip_iter_free(it);
  return out;
}

}  // namespace omni::recorder
