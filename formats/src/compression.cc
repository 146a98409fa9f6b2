#include "omni/formats/compression.h"

#include <cstring>

#include <lz4frame.h>
#include <zstd.h>

namespace omni::formats {

const char* ToString(Compression c) { return EnumToString(c, kCompressionNames); }

Result<Compression> CompressionFromString(std::string_view name) { return EnumFromString(name, kCompressionNames); }

const char* McapName(Compression c) { return c == Compression::kNone ? "" : ToString(c); }

Result<Compression> CompressionFromMcapName(std::string_view name) {
  if (name.empty()) return Compression::kNone;
  if (name == "lz4") return Compression::kLz4;
  if (name == "zstd") return Compression::kZstd;
  return UnimplementedError("unsupported chunk compression '" + std::string(name) + "'");
}

Status CompressInto(Compression c, std::string_view data, int level, std::string* out) {
  switch (c) {
    case Compression::kNone:
      out->assign(data);
      return Status::Ok();
    case Compression::kZstd: {
      out->resize(ZSTD_compressBound(data.size()));
      const size_t n = ZSTD_compress(out->data(), out->size(), data.data(), data.size(), level > 0 ? level : 1);
      if (ZSTD_isError(n)) return InternalError(std::string("zstd compression failed: ") + ZSTD_getErrorName(n));
      out->resize(n);
      return Status::Ok();
    }
    case Compression::kLz4: {
      LZ4F_preferences_t prefs = LZ4F_INIT_PREFERENCES;
      prefs.compressionLevel = level;
      prefs.frameInfo.contentSize = data.size();
      out->resize(LZ4F_compressFrameBound(data.size(), &prefs));
      const size_t n = LZ4F_compressFrame(out->data(), out->size(), data.data(), data.size(), &prefs);
      if (LZ4F_isError(n)) return InternalError(std::string("lz4 compression failed: ") + LZ4F_getErrorName(n));
      out->resize(n);
      return Status::Ok();
    }
  }
  return InternalError("unknown compression");
}

Result<std::string> Compress(Compression c, std::string_view data, int level) {
  std::string out;
  OMNI_RETURN_IF_ERROR(CompressInto(c, data, level, &out));
  return out;
}

Status DecompressInto(Compression c, std::string_view data, uint64_t uncompressed_size, std::string* out) {
  // Refuse absurd sizes before allocating (a corrupt header must not exhaust memory).
  constexpr uint64_t kMaxChunk = uint64_t{4} << 30;
  if (uncompressed_size > kMaxChunk) {
    return DataLossError("declared uncompressed size " + std::to_string(uncompressed_size) + " exceeds 4 GiB");
  }
  switch (c) {
    case Compression::kNone:
      if (data.size() != uncompressed_size) {
        return DataLossError("uncompressed chunk holds " + std::to_string(data.size()) + " bytes, header says " + std::to_string(uncompressed_size));
      }
      if (out->size() < uncompressed_size) out->resize(uncompressed_size);
      std::memcpy(out->data(), data.data(), data.size());
      return Status::Ok();
    case Compression::kZstd: {
      // Check the frame's own size field before allocating what the chunk header claims.
      const unsigned long long frame_size = ZSTD_getFrameContentSize(data.data(), data.size());
      if (frame_size == ZSTD_CONTENTSIZE_ERROR) return DataLossError("zstd: not a zstd frame");
      if (frame_size != ZSTD_CONTENTSIZE_UNKNOWN && frame_size != uncompressed_size) {
        return DataLossError("zstd frame holds " + std::to_string(frame_size) + " bytes, header says " + std::to_string(uncompressed_size));
      }
      if (out->size() < uncompressed_size) out->resize(uncompressed_size);  // Grows only: no zero-fill of a reused buffer.
      const size_t n = ZSTD_decompress(out->data(), uncompressed_size, data.data(), data.size());
      if (ZSTD_isError(n)) return DataLossError(std::string("zstd: ") + ZSTD_getErrorName(n));
      if (n != uncompressed_size) {
        return DataLossError("zstd chunk decompressed to " + std::to_string(n) + " bytes, header says " + std::to_string(uncompressed_size));
      }
      return Status::Ok();
    }
    case Compression::kLz4: {
      LZ4F_dctx* ctx = nullptr;
      if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION))) return InternalError("lz4 context");
      size_t out_pos = 0, in_pos = 0;
      {
        // The frame header may carry the content size: check it before allocating.
        LZ4F_frameInfo_t frame_info;
        size_t header_bytes = data.size();
        const size_t r = LZ4F_getFrameInfo(ctx, &frame_info, data.data(), &header_bytes);
        if (LZ4F_isError(r)) {
          LZ4F_freeDecompressionContext(ctx);
          return DataLossError(std::string("lz4: ") + LZ4F_getErrorName(r));
        }
        if (frame_info.contentSize != 0 && frame_info.contentSize != uncompressed_size) {
          LZ4F_freeDecompressionContext(ctx);
          return DataLossError("lz4 frame holds " + std::to_string(frame_info.contentSize) + " bytes, header says " + std::to_string(uncompressed_size));
        }
        in_pos = header_bytes;
      }
      if (out->size() < uncompressed_size) out->resize(uncompressed_size);
      Status status;
      while (in_pos < data.size()) {
        size_t out_n = uncompressed_size - out_pos, in_n = data.size() - in_pos;
        const size_t r = LZ4F_decompress(ctx, out->data() + out_pos, &out_n, data.data() + in_pos, &in_n, nullptr);
        if (LZ4F_isError(r)) {
          status = DataLossError(std::string("lz4: ") + LZ4F_getErrorName(r));
          break;
        }
        out_pos += out_n;
        in_pos += in_n;
        if (r == 0) break;  // Frame complete.
        if (in_n == 0 && out_n == 0) {
          status = DataLossError("lz4: frame larger than the declared uncompressed size");
          break;
        }
      }
      LZ4F_freeDecompressionContext(ctx);
      if (!status.ok()) return status;
      if (out_pos != uncompressed_size) {
        return DataLossError("lz4 chunk decompressed to " + std::to_string(out_pos) + " bytes, header says " + std::to_string(uncompressed_size));
      }
      return Status::Ok();
    }
  }
  return InternalError("unknown compression");
}

Result<std::string> Decompress(Compression c, std::string_view data, uint64_t uncompressed_size) {
  std::string out;
  OMNI_RETURN_IF_ERROR(DecompressInto(c, data, uncompressed_size, &out));
  out.resize(uncompressed_size);
  return out;
}

}  // namespace omni::formats
