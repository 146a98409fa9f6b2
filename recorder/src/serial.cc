#include "omni/recorder/serial.h"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <linux/serial.h>
#include <sys/ioctl.h>

#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <map>
#include <cstring>

namespace omni::recorder {
namespace {

bool BaudConstant(int baud, speed_t* out) {
  struct Entry {
    int baud;
    speed_t c;
  };
  static const Entry kTable[] = {{9600, B9600},       {19200, B19200},     {38400, B38400},     {57600, B57600},
                                 {115200, B115200},   {230400, B230400},   {460800, B460800},   {500000, B500000},
                                 {576000, B576000},   {921600, B921600},   {1000000, B1000000}, {1500000, B1500000},
                                 {2000000, B2000000}, {3000000, B3000000}, {4000000, B4000000}};
  for (const Entry& e : kTable) {
    if (e.baud == baud) return *out = e.c, true;
  }
  return false;
}

}  // namespace

Result<SerialPort> SerialPort::Open(const std::string& path, int baud) {
  speed_t speed;
  if (!BaudConstant(baud, &speed)) return InvalidArgumentError(path + ": unsupported baud rate " + std::to_string(baud));
  const int fd = open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return IoError("cannot open " + path + ": " + std::strerror(errno));
  termios t{};
  if (tcgetattr(fd, &t) != 0) {
    const int e = errno;
    close(fd);
    return IoError(path + ": not a serial port (" + std::strerror(e) + ")");
  }
  cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS | PARENB);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  if (cfsetispeed(&t, speed) != 0 || cfsetospeed(&t, speed) != 0 || tcsetattr(fd, TCSANOW, &t) != 0) {
    const int e = errno;
    close(fd);
    return IoError(path + ": cannot set " + std::to_string(baud) + " baud raw mode: " + std::strerror(e));
  }
  tcflush(fd, TCIOFLUSH);
  return SerialPort(fd, path);
}

SerialPort::SerialPort(SerialPort&& o) noexcept : fd_(o.fd_), path_(std::move(o.path_)) { o.fd_ = -1; }
SerialPort& SerialPort::operator=(SerialPort&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) close(fd_);
    fd_ = o.fd_, path_ = std::move(o.path_);
    o.fd_ = -1;
  }
  return *this;
}
SerialPort::~SerialPort() {
  if (fd_ >= 0) close(fd_);
}

Result<size_t> SerialPort::Read(uint8_t* data, size_t n, int timeout_ms) {
  pollfd p{fd_, POLLIN, 0};
  const int r = poll(&p, 1, timeout_ms);
  if (r < 0) return errno == EINTR ? Result<size_t>(size_t{0}) : Result<size_t>(IoError(path_ + ": poll: " + std::strerror(errno)));
  if (r == 0) return size_t{0};
  if (p.revents & (POLLERR | POLLNVAL)) return IoError(path_ + ": the device reported an error (unplugged?)");
  const ssize_t got = read(fd_, data, n);
  if (got < 0) {
    if (errno == EAGAIN || errno == EINTR) return size_t{0};
    return IoError(path_ + ": read: " + std::strerror(errno));
  }
  if (got == 0 && (p.revents & POLLHUP)) return IoError(path_ + ": the other end closed the line");
  return static_cast<size_t>(got);
}

Status SerialPort::Write(const uint8_t* data, size_t n) {
  size_t done = 0;
  while (done < n) {
    const ssize_t w = write(fd_, data + done, n - done);
    if (w < 0) {
      if (errno == EAGAIN || errno == EINTR) {
        pollfd p{fd_, POLLOUT, 0};
        poll(&p, 1, 100);
        continue;
      }
      return IoError(path_ + ": write: " + std::strerror(errno));
    }
    done += static_cast<size_t>(w);
  }
  return Status::Ok();
}

std::vector<std::string> ListSerialPorts() {
  namespace fs = std::filesystem;
  std::error_code ec;
  std::map<std::string, std::string> by_id;  // Canonical device -> its by-id name.
  for (const auto& e : fs::directory_iterator("/dev/serial/by-id", ec)) {
    by_id[fs::canonical(e.path(), ec).string()] = e.path().filename().string();
  }
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator("/dev", ec)) {
    const std::string name = e.path().filename().string();
    const bool usb_or_soc = name.rfind("ttyACM", 0) == 0 || name.rfind("ttyUSB", 0) == 0 || name.rfind("ttyTHS", 0) == 0 ||
                            name.rfind("ttyAMA", 0) == 0 || name.rfind("ttymxc", 0) == 0;
    if (!usb_or_soc && name.rfind("ttyS", 0) != 0) continue;
    if (!usb_or_soc) {
      // Legacy 8250 ports exist whether or not a UART is there: ask the driver.
      const int fd = open(e.path().c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
      if (fd < 0) continue;
      serial_struct ss{};
      const bool real = ioctl(fd, TIOCGSERIAL, &ss) == 0 && ss.type != PORT_UNKNOWN;
      close(fd);
      if (!real) continue;
    }
    const auto id = by_id.find(e.path().string());
    out.push_back(e.path().string() + (id != by_id.end() ? " (" + id->second + ")" : ""));
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace omni::recorder
