#pragma once
// A serial port in raw mode (termios): the flight-controller and MCU links.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni::recorder {

class SerialPort {
 public:
  // Opens `path` raw (8N1, no flow control, no line discipline) at `baud` (9600 .. 4000000).
  static Result<SerialPort> Open(const std::string& path, int baud);
  SerialPort(SerialPort&& o) noexcept;
  SerialPort& operator=(SerialPort&& o) noexcept;
  SerialPort(const SerialPort&) = delete;
  ~SerialPort();
  // Up to n bytes; waits at most timeout_ms for the first (0 bytes: timeout).
  Result<size_t> Read(uint8_t* data, size_t n, int timeout_ms);
  Status Write(const uint8_t* data, size_t n);
  const std::string& path() const { return path_; }

 private:
  SerialPort(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  int fd_ = -1;
  std::string path_;
};

// `omni devices`: serial ports that exist (USB CDC/serial adapters, SoC UARTs, 8250 ports with a
// UART behind them), with their /dev/serial/by-id names where udev made them.
std::vector<std::string> ListSerialPorts();

}  // namespace omni::recorder
