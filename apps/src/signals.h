#pragma once
// SIGINT / SIGTERM turn a flag on, so long commands stop cleanly (files closed, work recorded).
#include <signal.h>

#include <atomic>

namespace omni::apps {

inline std::atomic<bool>& StopRequested() {
  static std::atomic<bool> stop{false};
  return stop;
}

inline void CatchStopSignals() {
  struct sigaction sa {};
  sa.sa_handler = [](int) { StopRequested() = true; };
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace omni::apps
