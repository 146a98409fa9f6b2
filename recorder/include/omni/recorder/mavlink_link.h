#pragma once
// The flight controller's MAVLink link as live mode uses it: ODOMETRY out over a UDP socket (PX4's
// MAVLink port on the companion link) or a serial port, and TIMESYNC requests answered on the
// clock of the ODOMETRY stamps, so that PX4 maps time_usec onto its own clock.
#include <netinet/in.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "omni/core/status.h"
#include "omni/recorder/serial.h"

namespace omni::recorder {

class MavlinkLink {
 public:
  // "udp:HOST:PORT" (IPv4) or "serial:PATH:BAUD".
  static Result<std::unique_ptr<MavlinkLink>> Open(const std::string& url);
  ~MavlinkLink();
  MavlinkLink(const MavlinkLink&) = delete;
  MavlinkLink& operator=(const MavlinkLink&) = delete;

  // One encoded MAVLink frame (thread-safe: the responder writes too).
  Status Send(const std::vector<uint8_t>& frame);
  // Answers TIMESYNC requests with `clock_ns` on a thread until StopResponder or destruction.
  void StartTimesyncResponder(std::function<int64_t()> clock_ns, uint8_t sysid, uint8_t compid);
  void StopResponder();
  std::atomic<uint64_t> timesync_replies{0};

 private:
  MavlinkLink() = default;
  int fd_ = -1;
  sockaddr_in addr_{};
  std::unique_ptr<SerialPort> serial_;
  std::atomic<bool> quit_{false};
  std::mutex write_mu_;
  std::thread responder_;
};

}  // namespace omni::recorder
