#pragma once
// CDR (XCDR1, little-endian, as ROS 2's rmw implementations write it) serialization. One field
// list per message type serves both directions: a type provides
//   template <typename A> void Fields(A& a, T& msg) { a(msg.x); a(msg.y); ... }
// and CdrWriter / CdrReader walk it. Primitives are aligned to their size relative to the start of
// the payload (after the 4-byte encapsulation header); strings carry a u32 length including the
// terminating NUL; sequences a u32 element count; fixed arrays nothing.

#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "omni/core/status.h"

namespace omni::formats::cdr {

// Encapsulation header of little-endian plain CDR.
inline constexpr char kHeaderLE[4] = {0x00, 0x01, 0x00, 0x00};

class CdrWriter {
 public:
  CdrWriter() { out_.append(kHeaderLE, 4); }

  template <typename T>
  std::enable_if_t<std::is_arithmetic_v<T>> operator()(const T& v) {
    Align(sizeof(T));
    char buf[sizeof(T)];
    std::memcpy(buf, &v, sizeof(T));  // Little-endian host (x86-64, aarch64).
    out_.append(buf, sizeof(T));
  }
  void operator()(const std::string& s) {
    (*this)(static_cast<uint32_t>(s.size() + 1));
    out_.append(s);
    out_.push_back('\0');
  }
  void operator()(const std::vector<uint8_t>& v) {
    (*this)(static_cast<uint32_t>(v.size()));
    out_.append(reinterpret_cast<const char*>(v.data()), v.size());
  }
  template <typename T, size_t N>
  void operator()(const std::array<T, N>& a) {
    for (const T& x : a) (*this)(x);
  }
  template <typename T>
  std::enable_if_t<std::is_class_v<T> || std::is_arithmetic_v<T>> operator()(const std::vector<T>& v) {
    (*this)(static_cast<uint32_t>(v.size()));
    for (const T& x : v) (*this)(x);
  }
  template <typename T>
  auto operator()(const T& msg) -> decltype(Fields(std::declval<CdrWriter&>(), const_cast<T&>(msg)), void()) {
    Fields(*this, const_cast<T&>(msg));
  }

  std::string Take() { return std::move(out_); }

 private:
  void Align(size_t n) {
    const size_t pos = out_.size() - 4;
    out_.append((n - pos % n) % n, '\0');
  }
  std::string out_;
};

class CdrReader {
 public:
  explicit CdrReader(std::string_view data) : data_(data) {
    if (data_.size() < 4) {
      Fail("shorter than the 4-byte encapsulation header");
    } else if (data_[0] != 0x00 || data_[1] != 0x01) {
      Fail("not little-endian plain CDR (encapsulation " + std::to_string(static_cast<int>(data_[0])) + "," + std::to_string(static_cast<int>(data_[1])) + ")");
    }
    pos_ = 4;
  }

  template <typename T>
  std::enable_if_t<std::is_arithmetic_v<T>> operator()(T& v) {
    if (!Align(sizeof(T)) || !Need(sizeof(T))) return;
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
  }
  void operator()(std::string& s) {
    uint32_t n = 0;
    (*this)(n);
    if (!Need(n)) return;
    if (n == 0) {
      s.clear();
      return;
    }
    s.assign(data_.data() + pos_, n - 1);  // Drop the NUL.
    pos_ += n;
  }
  void operator()(std::vector<uint8_t>& v) {
    uint32_t n = 0;
    (*this)(n);
    if (!Need(n)) return;
    v.assign(data_.data() + pos_, data_.data() + pos_ + n);
    pos_ += n;
  }
  template <typename T, size_t N>
  void operator()(std::array<T, N>& a) {
    for (T& x : a) (*this)(x);
  }
  template <typename T>
  std::enable_if_t<std::is_class_v<T> || std::is_arithmetic_v<T>> operator()(std::vector<T>& v) {
    uint32_t n = 0;
    (*this)(n);
    // Each element takes at least one byte: a count beyond the remaining bytes is corrupt.
    if (!ok() || n > data_.size() - pos_) {
      Fail("sequence of " + std::to_string(n) + " elements exceeds the message");
      return;
    }
    v.resize(n);
    for (T& x : v) (*this)(x);
  }
  template <typename T>
  auto operator()(T& msg) -> decltype(Fields(std::declval<CdrReader&>(), msg), void()) {
    Fields(*this, msg);
  }

  bool ok() const { return error_.empty(); }
  Status status(const char* type) const {
    if (ok()) return Status::Ok();
    return DataLossError(std::string(type) + " (CDR): " + error_);
  }

 private:
  bool Align(size_t n) {
    const size_t rel = pos_ - 4;
    const size_t pad = (n - rel % n) % n;
    if (!Need(pad)) return false;
    pos_ += pad;
    return true;
  }
  bool Need(size_t n) {
    if (!ok()) return false;
    if (n > data_.size() - pos_) {
      Fail("field at byte " + std::to_string(pos_) + " needs " + std::to_string(n) + " bytes, " + std::to_string(data_.size() - pos_) + " left");
      return false;
    }
    return true;
  }
  void Fail(std::string why) {
    if (ok()) error_ = std::move(why);
  }

  std::string_view data_;
  size_t pos_ = 0;
  std::string error_;
};

}  // namespace omni::formats::cdr
