#pragma once
// MCAP records (https://mcap.dev/spec), written from the specification: one struct per record
// type, with their binary encoding and decoding. All integers are little-endian; strings and
// byte arrays carry a length prefix (u32, or u64 for Chunk records and Attachment data); maps and
// arrays carry a u32 byte-length prefix.
//
// Decoding is tolerant in the ways the specification asks: fields appended by a newer writer
// (bytes after the last known field) are ignored, and unknown opcodes decode to UnknownRecord.

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "omni/core/status.h"

namespace omni::formats::mcap {

// "\x89MCAP0\r\n": at the start and at the end of every file.
inline constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr size_t kMagicSize = 8;
// opcode (1) + length (8).
inline constexpr size_t kRecordPrefixSize = 9;
// A Footer record: prefix + summary_start (8) + summary_offset_start (8) + summary_crc (4).
inline constexpr size_t kFooterRecordSize = kRecordPrefixSize + 20;

enum class Opcode : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const char* OpcodeName(uint8_t opcode);  // "Header", ..., or "Unknown".

using StringMap = std::map<std::string, std::string>;

struct Header {
  std::string profile;
  std::string library;
};
struct Footer {
  uint64_t summary_start = 0;         // Offset of the summary section; 0 if none.
  uint64_t summary_offset_start = 0;  // Offset of the first SummaryOffset record; 0 if none.
  uint32_t summary_crc = 0;           // CRC of the summary section through summary_offset_start.
};
struct Schema {
  uint16_t id = 0;  // > 0; 0 means "no schema" in a Channel.
  std::string name;
  std::string encoding;
  std::string data;
};
struct Channel {
  uint16_t id = 0;
  uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;
  StringMap metadata;
};
struct Message {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time = 0;      // ns.
  uint64_t publish_time = 0;  // ns.
  std::string data;
};
struct Chunk {
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  uint64_t uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;  // 0: not computed.
  std::string compression;        // "", "zstd" or "lz4".
  std::string records;            // Compressed bytes.
};
struct MessageIndex {
  uint16_t channel_id = 0;
  std::vector<std::pair<uint64_t, uint64_t>> records;  // (log_time, offset in the uncompressed chunk).
};
struct ChunkIndex {
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  uint64_t chunk_start_offset = 0;
  uint64_t chunk_length = 0;
  std::map<uint16_t, uint64_t> message_index_offsets;
  uint64_t message_index_length = 0;
  std::string compression;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
};
struct Attachment {
  uint64_t log_time = 0;
  uint64_t create_time = 0;
  std::string name;
  std::string media_type;
  std::string data;
  uint32_t crc = 0;  // Of the preceding fields; 0: not computed.
};
struct AttachmentIndex {
  uint64_t offset = 0;
  uint64_t length = 0;
  uint64_t log_time = 0;
  uint64_t create_time = 0;
  uint64_t data_size = 0;
  std::string name;
  std::string media_type;
};
struct Statistics {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0;
  uint32_t attachment_count = 0;
  uint32_t metadata_count = 0;
  uint32_t chunk_count = 0;
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};
struct Metadata {
  std::string name;
  StringMap metadata;
};
struct MetadataIndex {
  uint64_t offset = 0;
  uint64_t length = 0;
  std::string name;
};
struct SummaryOffset {
  uint8_t group_opcode = 0;
  uint64_t group_start = 0;
  uint64_t group_length = 0;
};
struct DataEnd {
  uint32_t data_section_crc = 0;  // 0: not computed.
};
struct UnknownRecord {
  uint8_t opcode = 0;
  std::string content;
};

using Record = std::variant<Header, Footer, Schema, Channel, Message, Chunk, MessageIndex, ChunkIndex, Attachment,
                            AttachmentIndex, Statistics, Metadata, MetadataIndex, SummaryOffset, DataEnd,
                            UnknownRecord>;

uint8_t OpcodeOf(const Record& record);

// Appends v little-endian (the byte order of every MCAP integer).
template <typename T>
inline void AppendLittleEndian(std::string* out, T v) {
  char buf[sizeof(T)];
  for (size_t i = 0; i < sizeof(T); ++i) buf[i] = static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xFF);
  out->append(buf, sizeof(T));
}

// Appends the full record (opcode, length, content) to *out.
void EncodeRecord(const Record& record, std::string* out);
// The CRC an Attachment record carries: of its fields from log_time through data.
uint32_t AttachmentCrc(const Attachment& a);

// Decodes a record's content. Bytes after the last known field are ignored; a content too short
// for the known fields is an error naming the field.
Result<Record> DecodeRecord(uint8_t opcode, std::string_view content);
// A Chunk record's fields with its records viewed in `content`, not copied (the indexed reader's
// path: the compressed bytes go straight to the decompressor).
struct ChunkView {
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  uint64_t uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;
  std::string compression;
  std::string_view records;
};
Result<ChunkView> DecodeChunkView(std::string_view content);

}  // namespace omni::formats::mcap
