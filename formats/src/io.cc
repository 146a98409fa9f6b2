#include "omni/formats/io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>

namespace omni::formats {

Status BufferSink::Write(const void* data, size_t size) {
  buffer_.append(static_cast<const char*>(data), size);
  return Status::Ok();
}

Result<std::unique_ptr<FileSink>> FileSink::Open(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return IoError("cannot create '" + path + "': " + std::strerror(errno));
  std::setvbuf(f, nullptr, _IOFBF, 1 << 20);
  return std::unique_ptr<FileSink>(new FileSink(f, path));
}

FileSink::~FileSink() {
  if (file_ != nullptr) std::fclose(file_);
}

Status FileSink::Write(const void* data, size_t size) {
  if (file_ == nullptr) return FailedPreconditionError("write to closed file '" + path_ + "'");
  if (std::fwrite(data, 1, size, file_) != size) {
    return IoError("cannot write '" + path_ + "' at byte " + std::to_string(position_) + ": " + std::strerror(errno));
  }
  position_ += size;
  return Status::Ok();
}

Status FileSink::Flush(bool sync) {
  if (file_ == nullptr) return Status::Ok();
  if (std::fflush(file_) != 0) return IoError("cannot flush '" + path_ + "': " + std::strerror(errno));
  if (sync && ::fsync(fileno(file_)) != 0) return IoError("cannot sync '" + path_ + "': " + std::strerror(errno));
  return Status::Ok();
}

Status FileSink::Close() {
  if (file_ == nullptr) return Status::Ok();
  const bool ok = std::fflush(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!ok || !closed) return IoError("cannot close '" + path_ + "': " + std::strerror(errno));
  return Status::Ok();
}

Status BufferSource::Read(uint64_t offset, uint64_t size, std::string* out) const {
  if (offset > data_.size() || size > data_.size() - offset) {
    return DataLossError(name_ + ": read of " + std::to_string(size) + " bytes at byte " + std::to_string(offset) +
                         " passes the end (" + std::to_string(data_.size()) + " bytes)");
  }
  out->assign(data_, offset, size);
  return Status::Ok();
}

Result<std::unique_ptr<FileSource>> FileSource::Open(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return NotFoundError("cannot open '" + path + "': " + std::strerror(errno));
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return IoError("'" + path + "' is not a regular file");
  }
  return std::unique_ptr<FileSource>(new FileSource(fd, static_cast<uint64_t>(st.st_size), path));
}

FileSource::~FileSource() { ::close(fd_); }

Status FileSource::Read(uint64_t offset, uint64_t size, std::string* out) const {
  if (offset > size_ || size > size_ - offset) {
    return DataLossError(path_ + ": read of " + std::to_string(size) + " bytes at byte " + std::to_string(offset) +
                         " passes the end (" + std::to_string(size_) + " bytes)");
  }
  out->resize(size);
  uint64_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(fd_, out->data() + done, size - done, static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return IoError(path_ + ": read failed at byte " + std::to_string(offset + done) + ": " + std::strerror(errno));
    done += static_cast<uint64_t>(n);
  }
  return Status::Ok();
}

namespace {

// Slicing-by-8 tables, built once at compile time.
struct Crc32Tables {
  std::array<std::array<uint32_t, 256>, 8> t{};
  constexpr Crc32Tables() {
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[0][i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i) {
      for (int s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFF];
    }
  }
};
constexpr Crc32Tables kCrcTables;

}  // namespace

uint32_t Crc32Update(uint32_t crc, const void* data, size_t size) {
  const auto& t = kCrcTables.t;
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  while (size >= 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    lo ^= crc;
    crc = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^ t[3][hi & 0xFF] ^
          t[2][(hi >> 8) & 0xFF] ^ t[1][(hi >> 16) & 0xFF] ^ t[0][hi >> 24];
    p += 8;
    size -= 8;
  }
  while (size--) crc = t[0][(crc ^ *p++) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

}  // namespace omni::formats
