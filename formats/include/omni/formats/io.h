#pragma once
// Small byte I/O interfaces, so that the MCAP writer and readers run on files and on memory
// buffers alike (tests and benchmarks run in memory).

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni::formats {

// A sequential byte sink.
class ByteSink {
 public:
  virtual ~ByteSink() = default;
  virtual Status Write(const void* data, size_t size) = 0;
  // Bytes written so far.
  virtual uint64_t Position() const = 0;
  // Pushes buffered bytes to the operating system (and, with sync, to the device).
  virtual Status Flush(bool sync = false) = 0;
  virtual Status Close() = 0;
};

// A random-access byte source of known size.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  virtual uint64_t Size() const = 0;
  // Reads exactly `size` bytes at `offset` into *out; fails (kDataLoss) when the source is shorter.
  virtual Status Read(uint64_t offset, uint64_t size, std::string* out) const = 0;
  // A name for messages (the file path, or "<memory>").
  virtual std::string Name() const = 0;
};

class BufferSink : public ByteSink {
 public:
  Status Write(const void* data, size_t size) override;
  uint64_t Position() const override { return buffer_.size(); }
  Status Flush(bool) override { return Status::Ok(); }
  Status Close() override { return Status::Ok(); }
  const std::string& buffer() const { return buffer_; }
  std::string& buffer() { return buffer_; }

 private:
  std::string buffer_;
};

class FileSink : public ByteSink {
 public:
  // Creates or truncates `path`.
  static Result<std::unique_ptr<FileSink>> Open(const std::string& path);
  ~FileSink() override;
  Status Write(const void* data, size_t size) override;
  uint64_t Position() const override { return position_; }
  Status Flush(bool sync) override;
  Status Close() override;
  const std::string& path() const { return path_; }

 private:
  FileSink(std::FILE* f, std::string path) : file_(f), path_(std::move(path)) {}
  std::FILE* file_;
  std::string path_;
  uint64_t position_ = 0;
};

class BufferSource : public ByteSource {
 public:
  explicit BufferSource(std::string data, std::string name = "<memory>")
      : data_(std::move(data)), name_(std::move(name)) {}
  uint64_t Size() const override { return data_.size(); }
  Status Read(uint64_t offset, uint64_t size, std::string* out) const override;
  std::string Name() const override { return name_; }

 private:
  std::string data_;
  std::string name_;
};

class FileSource : public ByteSource {
 public:
  static Result<std::unique_ptr<FileSource>> Open(const std::string& path);
  ~FileSource() override;
  uint64_t Size() const override { return size_; }
  Status Read(uint64_t offset, uint64_t size, std::string* out) const override;
  std::string Name() const override { return path_; }

 private:
  FileSource(int fd, uint64_t size, std::string path) : fd_(fd), size_(size), path_(std::move(path)) {}
  int fd_;
  uint64_t size_;
  std::string path_;
};

// CRC-32 (ISO-HDLC / zlib polynomial 0xEDB88320), as MCAP uses. Update with crc = 0 to start;
// Crc32Update(Crc32Update(0, a), b) == Crc32 of a followed by b.
uint32_t Crc32Update(uint32_t crc, const void* data, size_t size);
inline uint32_t Crc32(const void* data, size_t size) { return Crc32Update(0, data, size); }
// The CRC of a followed by b, from the CRCs of a and b and the length of b.
uint32_t Crc32Combine(uint32_t crc_a, uint32_t crc_b, uint64_t size_b);

}  // namespace omni::formats
