#include "omni/formats/io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <zlib.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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
    return DataLossError(name_ + ": read of " + std::to_string(size) + " bytes at byte " + std::to_string(offset) + " passes the end (" +
                         std::to_string(data_.size()) + " bytes)");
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
    return DataLossError(path_ + ": read of " + std::to_string(size) + " bytes at byte " + std::to_string(offset) + " passes the end (" +
                         std::to_string(size_) + " bytes)");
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

uint32_t Crc32Zlib(uint32_t crc, const uint8_t* p, size_t size) {
  // zlib's implementation (braided tables, ~4 instructions a byte); zlib takes lengths in
  // unsigned int pieces.
  uLong c = crc;
  while (size > 0) {
    const uInt n = static_cast<uInt>(std::min<size_t>(size, 1u << 30));
    c = crc32(c, p, n);
    p += n;
    size -= n;
  }
  return static_cast<uint32_t>(c);
}

#if defined(__x86_64__)
// Carry-less multiplication folding (Gopal et al., "Fast CRC Computation for Generic Polynomials
// Using PCLMULQDQ Instruction", Intel 2009), in the bit-reflected domain of this CRC: a 128-bit
// block of the message is moved forward over the next N bits by multiplying its low half (the
// earlier, higher-degree bits) by x^(N+32) mod P and its high half by x^(N-32) mod P (both
// bit-reflected and shifted by one, the paper's constants) and adding the products to the block
// there; the CRC does not change. Four blocks at a time fold over 512 bits, the last over 128. What
// remains (the folded block and a tail under 16 bytes) is a short message with the same CRC
// from state 0, which zlib finishes: crc32(~0, m) is ~(the register after m from state 0).
// About 0.2 instructions a byte against zlib's 4.
__attribute__((target("pclmul,sse2"))) inline __m128i Load128(const uint8_t* q) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q)); }

// x's two halves times k's: the block carried forward over k's distance.
__attribute__((target("pclmul,sse2"))) inline __m128i Fold(__m128i x, __m128i k) {
  return _mm_xor_si128(_mm_clmulepi64_si128(x, k, 0x00), _mm_clmulepi64_si128(x, k, 0x11));
}

__attribute__((target("pclmul,sse2"))) uint32_t Crc32Fold(uint32_t crc, const uint8_t* p, size_t size) {
  // (high, low): x^(N-32) and x^(N+32) mod P for N = 512 and 128.
  const __m128i k512 = _mm_set_epi64x(0x1c6e41596, 0x154442bd4);
  const __m128i k128 = _mm_set_epi64x(0x0ccaa009e, 0x1751997d0);
  // The starting state enters as the first four bytes of the message added to it.
  __m128i x0 = _mm_xor_si128(Load128(p), _mm_cvtsi32_si128(static_cast<int>(~crc)));
  __m128i x1 = Load128(p + 16), x2 = Load128(p + 32), x3 = Load128(p + 48);
  p += 64;
  size -= 64;
  for (; size >= 64; p += 64, size -= 64) {
    x0 = _mm_xor_si128(Fold(x0, k512), Load128(p));
    x1 = _mm_xor_si128(Fold(x1, k512), Load128(p + 16));
    x2 = _mm_xor_si128(Fold(x2, k512), Load128(p + 32));
    x3 = _mm_xor_si128(Fold(x3, k512), Load128(p + 48));
  }
  __m128i x = _mm_xor_si128(Fold(x0, k128), x1);
  x = _mm_xor_si128(Fold(x, k128), x2);
  x = _mm_xor_si128(Fold(x, k128), x3);
  for (; size >= 16; p += 16, size -= 16) x = _mm_xor_si128(Fold(x, k128), Load128(p));
  uint8_t rest[32];
  _mm_storeu_si128(reinterpret_cast<__m128i*>(rest), x);
  std::memcpy(rest + 16, p, size);
  return Crc32Zlib(0xffffffffu, rest, 16 + size);
}

bool HaveClmul() {
  static const bool have = __builtin_cpu_supports("pclmul");
  return have;
}
#endif

}  // namespace

uint32_t Crc32Update(uint32_t crc, const void* data, size_t size) {
  const auto* p = static_cast<const uint8_t*>(data);
#if defined(__x86_64__)
  // Below a few blocks zlib's tables are as fast as the set-up.
  if (size >= 256 && HaveClmul()) return Crc32Fold(crc, p, size);
#endif
  return Crc32Zlib(crc, p, size);
}

uint32_t Crc32Combine(uint32_t crc_a, uint32_t crc_b, uint64_t size_b) {
  return static_cast<uint32_t>(crc32_combine64(crc_a, crc_b, static_cast<z_off64_t>(size_b)));
}

}  // namespace omni::formats
