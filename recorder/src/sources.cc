#include "omni/recorder/sources.h"

#include <time.h>

#include <cerrno>
#include <cmath>

namespace omni::recorder {

int64_t HostNowNs() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

void SleepUntilNs(int64_t t_ns) {
  timespec t{};
  t.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  t.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
  }
}

TriggerGrid::TriggerGrid(double rate_hz, double pulse_us, int64_t start_ns) {
  const uint64_t period_us = static_cast<uint64_t>(std::llround(1e6 / rate_hz));
  const uint64_t width_us = std::min<uint64_t>(static_cast<uint64_t>(std::max(1.0, pulse_us)), period_us - 1);
  omk_trigger_init(&s_, static_cast<uint64_t>(start_ns / 1000), period_us, width_us);
  s_.max_late_us = period_us / 4;
}

void TriggerGrid::SleepToFall() {
  SleepUntilNs(static_cast<int64_t>(s_.edge_us + s_.width_us) * 1000);  // The scheduler's level follows at its next poll.
}

}  // namespace omni::recorder
