#pragma once
// A flight controller on a pseudo-terminal, for the recorder's tests: the recorder opens the
// slave like a real serial port (termios raw, its own baud), so the real termios and MAVLink
// path runs. The fake streams HIGHRES_IMU at rate_hz on its own clock (an offset and drift_ppm
// against the host's) once the first TIMESYNC request arrives (as a companion link comes up),
// answers every TIMESYNC (one MAVLink sequence over all its messages, as a real FC), and on
// request corrupts the line: every garbage_every-th sample goes out as random bytes and a
// truncated frame (that sample is lost).
#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"

namespace omni::testing {

struct FakeFcOptions {
  double rate_hz = 500.0;
  double drift_ppm = 40.0;
  int64_t device_offset_ns = 5'000'000'000;  // Device clock at the host's start.
  int garbage_every = 0;                     // 0: a clean line.
  uint64_t seed = 7;
};

class FakeFlightController {
 public:
  explicit FakeFlightController(const FakeFcOptions& o) : o_(o) {}
  ~FakeFlightController() { Stop(); }

  // Opens the pty and starts the thread; returns the slave's path ("" on failure).
  std::string Start() {
    int slave = -1;
    char name[256] = {0};
    if (openpty(&master_, &slave, name, nullptr, nullptr) != 0) return "";
    termios t{};
    tcgetattr(slave, &t);
    cfmakeraw(&t);  // Until the recorder sets its own mode: no echo, no line editing.
    tcsetattr(slave, TCSANOW, &t);
    slave_ = slave;  // Kept open so the master never sees a hang-up between opens.
    fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
    host_start_ns_ = recorder::HostNowNs();
    thread_ = std::thread([this] { Run(); });
    return name;
  }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (master_ >= 0) close(master_), master_ = -1;
    if (slave_ >= 0) close(slave_), slave_ = -1;
  }
  uint64_t samples_sent() const { return sent_; }
  uint64_t truncated_sent() const { return truncated_; }
  uint64_t timesync_replies() const { return replies_; }
  // The device clock the fake stamps with, as a function of host time.
  int64_t DeviceNs(int64_t host_ns) const {
    return o_.device_offset_ns + static_cast<int64_t>((host_ns - host_start_ns_) * (1.0 + o_.drift_ppm * 1e-6));
  }

 private:
  void Write(const std::vector<uint8_t>& b) {
    size_t off = 0;
    while (off < b.size() && !stop_) {
      const ssize_t n = write(master_, b.data() + off, b.size() - off);
      if (n > 0) off += static_cast<size_t>(n);
      else std::this_thread::sleep_for(std::chrono::microseconds(200));  // The pty buffer is full.
    }
  }
  void Run() {
    std::mt19937_64 rng(o_.seed);
    recorder::MavlinkParser parser;
    std::vector<uint8_t> in(1024);
    std::vector<recorder::MavlinkFrame> frames;
    const int64_t period = static_cast<int64_t>(1e9 / o_.rate_hz);
    int64_t next = 0;
    uint8_t seq = 0;
    uint64_t k = 0;
    while (!stop_) {
      const ssize_t n = read(master_, in.data(), in.size());
      if (n > 0) {
        frames.clear();
        parser.Feed(in.data(), static_cast<size_t>(n), &frames);
        for (const auto& f : frames) {
          if (f.msgid != recorder::kMsgTimesync) continue;
          auto req = recorder::DecodeTimesync(f.payload);
          if (!req.ok() || req->tc1 != 0) continue;
          recorder::Timesync reply;
          reply.tc1 = DeviceNs(recorder::HostNowNs());
          reply.ts1 = req->ts1;
          Write(recorder::EncodeMavlink2(recorder::kMsgTimesync, recorder::EncodeTimesync(reply), seq++, 1, 1));
          ++replies_;
          if (next == 0) next = recorder::HostNowNs();
        }
      }
      const int64_t now = recorder::HostNowNs();
      if (next == 0 || now < next) {
        std::this_thread::sleep_for(std::chrono::microseconds(200));
        continue;
      }
      // One sample per period; a late loop catches up (as a real FC's UART buffer would).
      recorder::HighresImu m;
      const double t = (next - host_start_ns_) * 1e-9;
      m.time_usec = static_cast<uint64_t>(DeviceNs(next) / 1000);
      m.gyro[0] = static_cast<float>(0.1 * std::sin(t)), m.gyro[1] = 0.02f, m.gyro[2] = static_cast<float>(0.05 * std::cos(2 * t));
      m.acc[0] = 0.1f, m.acc[1] = -0.05f, m.acc[2] = -9.81f;
      m.fields_updated = 0x3F;
      std::vector<uint8_t> frame = recorder::EncodeMavlink2(recorder::kMsgHighresImu, recorder::EncodeHighresImu(m), seq++, 1, 1);
      if (o_.garbage_every > 0 && k % static_cast<uint64_t>(o_.garbage_every) == static_cast<uint64_t>(o_.garbage_every) - 1) {
        // Random bytes, then this sample's frame cut short: the sample is lost.
        std::vector<uint8_t> junk(7);
        for (auto& b : junk) b = static_cast<uint8_t>(rng());
        Write(junk);
        frame.resize(frame.size() / 2);
        Write(frame);
        ++truncated_;
        ++k;
        next += period;
        continue;
      }
      Write(frame);
      ++sent_;
      ++k;
      next += period;
    }
  }
  FakeFcOptions o_;
  int master_ = -1, slave_ = -1;
  int64_t host_start_ns_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> sent_{0}, truncated_{0}, replies_{0};
  std::thread thread_;
};

}  // namespace omni::testing
