#pragma once
// A progress bar on stderr for long commands: redrawn in place on a terminal, a line every 10%
// otherwise (CI logs, pipes). Apps only; libraries report progress through callbacks.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace omni::apps {

class ProgressBar {
 public:
  explicit ProgressBar(std::string label) : label_(std::move(label)), tty_(isatty(fileno(stderr))), t0_(std::chrono::steady_clock::now()) {}
  ~ProgressBar() { Finish(); }

  void Update(double fraction, const std::string& detail = "") {
    fraction = fraction < 0 ? 0 : fraction > 1 ? 1 : fraction;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    if (tty_) {
      if (elapsed - last_draw_ < 0.1 && fraction < 1) return;
      last_draw_ = elapsed;
      const int filled = static_cast<int>(fraction * 30);
      const double eta = fraction > 0.01 ? elapsed * (1 - fraction) / fraction : 0;
      std::fprintf(stderr, "\r%s [%s%s] %3.0f%% %5.0fs eta %4.0fs %s\033[K", label_.c_str(), std::string(filled, '#').c_str(),
                   std::string(30 - filled, '.').c_str(), 100 * fraction, elapsed, eta, detail.c_str());
      drawn_ = true;
    } else if (fraction >= next_line_) {
      std::fprintf(stderr, "%s: %3.0f%% (%.0f s) %s\n", label_.c_str(), 100 * fraction, elapsed, detail.c_str());
      next_line_ = static_cast<int>(fraction * 10 + 1) / 10.0;
    }
  }
  void Finish() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
  }

 private:
  std::string label_;
  bool tty_;
  std::chrono::steady_clock::time_point t0_;
  double last_draw_ = -1, next_line_ = 0.1;
  bool drawn_ = false;
};

}  // namespace omni::apps
