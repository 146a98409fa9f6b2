#pragma once
// Chunk compression for MCAP: zstd (frame format) and lz4 (frame format), or none.

#include <string>
#include <string_view>

#include "omni/core/enum_names.h"
#include "omni/core/status.h"

namespace omni::formats {

enum class Compression { kNone, kLz4, kZstd };

// Their names in options and on the command line (omni sim --compression, record.yaml's writer).
inline constexpr EnumName<Compression> kCompressionNames[] = {{Compression::kLz4, "lz4"}, {Compression::kZstd, "zstd"}, {Compression::kNone, "none"}};
// "none", "lz4", "zstd".
const char* ToString(Compression c);
Result<Compression> CompressionFromString(std::string_view name);
// MCAP's spelling in Chunk records: "", "lz4", "zstd".
const char* McapName(Compression c);
Result<Compression> CompressionFromMcapName(std::string_view name);

// level: zstd 1..19 (default 1); lz4 0 = fast, >= 3 high compression. Ignored for none.
Result<std::string> Compress(Compression c, std::string_view data, int level);
// The same into *out, reusing its capacity (no allocation in steady state).
Status CompressInto(Compression c, std::string_view data, int level, std::string* out);
// Decompresses to exactly `uncompressed_size` bytes; other sizes are an error (kDataLoss).
Result<std::string> Decompress(Compression c, std::string_view data, uint64_t uncompressed_size);
// The same into *out's first `uncompressed_size` bytes; *out grows (never shrinks), so a buffer
// reused chunk after chunk is neither reallocated nor zero-filled again.
Status DecompressInto(Compression c, std::string_view data, uint64_t uncompressed_size, std::string* out);

}  // namespace omni::formats
