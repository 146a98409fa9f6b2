#pragma once
// MCAP readers, from the specification.
//
// ReadMcapStream: a linear, tolerant pass over the whole file in file order, expanding chunks
// inline. It validates chunk, attachment, data-section and summary CRCs and reports every problem
// (with its byte offset) in the summary instead of stopping: a record that does not decode is
// skipped, a damaged chunk is skipped, and a file cut off anywhere yields every complete record
// (and chunk) before the cut.
//
// McapIndexedReader: opens a file through its footer and summary (a few reads, without reading the
// data section), then reads messages by time range and topic from the chunks that hold them, in
// log-time order. Files without a usable summary are indexed by one linear pass instead.

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/io.h"
#include "omni/formats/mcap_records.h"

namespace omni::formats {

struct McapStreamOptions {
  bool validate_crcs = true;  // Check chunk, attachment, data-section and summary CRCs.
};

// Where a record came from: its offset in the file, or for a record inside a chunk the chunk's
// offset and the record's offset in the uncompressed chunk.
struct McapRecordPosition {
  uint64_t offset = 0;
  bool in_chunk = false;
  uint64_t chunk_offset = 0;
  uint64_t length = 0;  // Of the whole record as stored (prefix, fields and any padding).
};

// A stretch of the file whose messages could not be read (a damaged or cut-off chunk), with the
// time range its chunk header declared when that much of it survived.
struct McapLostSpan {
  uint64_t offset = 0;
  uint64_t bytes = 0;
  bool has_time_range = false;
  uint64_t start_time = 0;
  uint64_t end_time = 0;
  std::string reason;
};

struct McapStreamSummary {
  uint64_t records = 0;           // Records delivered (chunk contents included).
  uint64_t messages = 0;
  uint64_t chunks = 0;            // Chunks read successfully.
  uint64_t chunks_damaged = 0;    // Chunks skipped (CRC, decompression, truncated content).
  uint64_t end_of_valid_data = 0; // Offset just past the last complete record.
  bool has_footer = false;        // A Footer and the closing magic were found.
  std::vector<std::string> problems;  // "byte 1234: ..." in file order.
  std::vector<McapLostSpan> lost;     // Chunks whose messages were not delivered.
};

// Calls on_record for every record in file order. Chunk records are delivered too (so callers
// can skip or copy them) followed by their contents (in_chunk = true). A non-OK status from the
// callback stops the read and is returned. Errors: not an MCAP file (bad magic, empty file).
Result<McapStreamSummary> ReadMcapStream(
    const ByteSource& source, const McapStreamOptions& options,
    const std::function<Status(const mcap::Record&, const McapRecordPosition&)>& on_record);

class McapIndexedReader {
 public:
  struct MessageFilter {
    uint64_t start_time = 0;                                 // Inclusive, log time ns.
    uint64_t end_time = std::numeric_limits<uint64_t>::max();  // Exclusive.
    std::set<std::string> topics;                            // Empty: all topics.
  };

  // The source must outlive the reader.
  static Result<std::unique_ptr<McapIndexedReader>> Open(const ByteSource* source);

  const mcap::Header& header() const { return header_; }
  const std::map<uint16_t, mcap::Schema>& schemas() const { return schemas_; }
  const std::map<uint16_t, mcap::Channel>& channels() const { return channels_; }
  const std::optional<mcap::Statistics>& statistics() const { return statistics_; }
  const std::vector<mcap::ChunkIndex>& chunk_indexes() const { return chunk_indexes_; }
  const std::vector<mcap::AttachmentIndex>& attachment_indexes() const { return attachment_indexes_; }
  const std::vector<mcap::MetadataIndex>& metadata_indexes() const { return metadata_indexes_; }
  // True when the index came from the file's summary; false when it was rebuilt by a scan.
  bool used_summary() const { return used_summary_; }
  // Problems met while opening (a bad summary CRC, a damaged chunk during the scan, ...).
  const std::vector<std::string>& problems() const { return problems_; }

  // Calls fn for every message in the filter, in log-time order (ties in file order). Reads only
  // the chunks whose time range overlaps the filter, one at a time.
  Status ReadMessages(const MessageFilter& filter,
                      const std::function<Status(const mcap::Channel&, const mcap::Message&)>& fn) const;

  // The MessageIndex records that follow a chunk (one per channel in it: each message's log time
  // and place), without reading the chunk; empty for a chunk written without them.
  Result<std::vector<mcap::MessageIndex>> ReadMessageIndexes(const mcap::ChunkIndex& index) const;

  Result<mcap::Attachment> ReadAttachment(const mcap::AttachmentIndex& index) const;
  Result<mcap::Metadata> ReadMetadata(const mcap::MetadataIndex& index) const;

 private:
  explicit McapIndexedReader(const ByteSource* source) : source_(source) {}
  Status LoadSummary(const mcap::Footer& footer, uint64_t footer_offset);
  Status Scan();
  // Decodes the records of one chunk (validating its CRC); fills schemas/channels it defines.
  Status ReadChunk(const mcap::ChunkIndex& index, std::vector<std::pair<uint64_t, mcap::Message>>* messages) const;

  const ByteSource* source_;
  mcap::Header header_;
  mutable std::map<uint16_t, mcap::Schema> schemas_;
  mutable std::map<uint16_t, mcap::Channel> channels_;
  std::optional<mcap::Statistics> statistics_;
  std::vector<mcap::ChunkIndex> chunk_indexes_;
  std::vector<mcap::AttachmentIndex> attachment_indexes_;
  std::vector<mcap::MetadataIndex> metadata_indexes_;
  std::vector<std::pair<uint64_t, uint64_t>> loose_messages_;  // (log_time, offset) outside chunks.
  bool used_summary_ = false;
  std::vector<std::string> problems_;
};

}  // namespace omni::formats
