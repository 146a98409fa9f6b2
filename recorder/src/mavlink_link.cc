#include "omni/recorder/mavlink_link.h"

#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "omni/recorder/mavlink.h"

namespace omni::recorder {

Result<std::unique_ptr<MavlinkLink>> MavlinkLink::Open(const std::string& url) {
  std::unique_ptr<MavlinkLink> m(new MavlinkLink());
  const size_t a = url.find(':'), b = url.rfind(':');
  if (a == std::string::npos || b == a) return InvalidArgumentError("mavlink: '" + url + "' is not udp:HOST:PORT or serial:PATH:BAUD");
  const std::string kind = url.substr(0, a), where = url.substr(a + 1, b - a - 1), num = url.substr(b + 1);
  char* end = nullptr;
  const long n = std::strtol(num.c_str(), &end, 10);
  if (num.empty() || *end != '\0' || n <= 0) return InvalidArgumentError("mavlink: '" + num + "' in '" + url + "' is not a port / baud rate");
  if (kind == "udp") {
    if (n > 65535) return InvalidArgumentError("mavlink: port " + num + " in '" + url + "' is above 65535");
    m->fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (m->fd_ < 0) return IoError(std::string("mavlink: socket: ") + std::strerror(errno));
    m->addr_.sin_family = AF_INET;
    m->addr_.sin_port = htons(static_cast<uint16_t>(n));
    if (inet_pton(AF_INET, where.c_str(), &m->addr_.sin_addr) != 1) return InvalidArgumentError("mavlink: '" + where + "' is not an IPv4 address");
    return m;
  }
  if (kind == "serial") {
    OMNI_ASSIGN_OR_RETURN(SerialPort port, SerialPort::Open(where, static_cast<int>(n)));
    m->serial_ = std::make_unique<SerialPort>(std::move(port));
    return m;
  }
  return InvalidArgumentError("mavlink: '" + kind + "' in '" + url + "' is not udp or serial");
}

MavlinkLink::~MavlinkLink() {
  StopResponder();
  if (fd_ >= 0) close(fd_);
}

void MavlinkLink::StopResponder() {
  quit_ = true;
  if (responder_.joinable()) responder_.join();
}

void MavlinkLink::StartTimesyncResponder(std::function<int64_t()> clock_ns, uint8_t sysid, uint8_t compid) {
  responder_ = std::thread([this, clock_ns = std::move(clock_ns), sysid, compid] {
    MavlinkParser parser;
    std::vector<uint8_t> buf(2048);
    std::vector<MavlinkFrame> frames;
    uint8_t seq = 0;
    while (!quit_) {
      ssize_t n = 0;
      sockaddr_in from{};
      if (serial_) {
        Result<size_t> r = serial_->Read(buf.data(), buf.size(), 20);
        n = r.ok() ? static_cast<ssize_t>(*r) : -1;
      } else {
        pollfd p{fd_, POLLIN, 0};
        if (poll(&p, 1, 20) <= 0) continue;
        socklen_t len = sizeof(from);
        n = recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &len);
      }
      if (n <= 0) continue;
      frames.clear();
      parser.Feed(buf.data(), static_cast<size_t>(n), &frames);
      for (const MavlinkFrame& f : frames) {
        if (f.msgid != kMsgTimesync) continue;
        Result<Timesync> req = DecodeTimesync(f.payload);
        if (!req.ok() || req->tc1 != 0) continue;  // Not a request.
        Timesync reply;
        reply.tc1 = clock_ns();
        reply.ts1 = req->ts1;
        reply.target_system = f.sysid, reply.target_component = f.compid;
        const std::vector<uint8_t> out = EncodeMavlink2(kMsgTimesync, EncodeTimesync(reply), seq++, sysid, compid);
        std::lock_guard<std::mutex> l(write_mu_);
        if (serial_) {
          if (!serial_->Write(out.data(), out.size()).ok()) continue;
        } else if (sendto(fd_, out.data(), out.size(), 0, reinterpret_cast<const sockaddr*>(&from), sizeof(from)) != static_cast<ssize_t>(out.size())) {
          continue;
        }
        ++timesync_replies;
      }
    }
  });
}

Status MavlinkLink::Send(const std::vector<uint8_t>& frame) {
  std::lock_guard<std::mutex> l(write_mu_);  // The responder writes too.
  if (serial_) return serial_->Write(frame.data(), frame.size());
  const ssize_t n = sendto(fd_, frame.data(), frame.size(), 0, reinterpret_cast<const sockaddr*>(&addr_), sizeof(addr_));
  if (n != static_cast<ssize_t>(frame.size())) return IoError(std::string("mavlink: sendto: ") + std::strerror(errno));
  return Status::Ok();
}

}  // namespace omni::recorder
