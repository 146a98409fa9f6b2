#include "omni/formats/io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <zlib.h>

#include <algorithm>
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

uint32_t Crc32Update(uint32_t crc, const void* data, size_t size) {
  // zlib's implementation (braided, several GB/s); zlib takes lengths in unsigned int pieces.
  const auto* p = static_cast<const Bytef*>(data);
  uLong c = crc;
  while (size > 0) {
    const uInt n = static_cast<uInt>(std::min<size_t>(size, 1u << 30));
    c = crc32(c, p, n);
    p += n;
    size -= n;
  }
  return static_cast<uint32_t>(c);
}

uint32_t Crc32Combine(uint32_t crc_a, uint32_t crc_b, uint64_t size_b) {
  return static_cast<uint32_t>(crc32_combine64(crc_a, crc_b, static_cast<z_off64_t>(size_b)));
}

}  // namespace omni::formats
