#pragma once
// An MCAP writer, from the specification: chunked or not, zstd / lz4 / no compression per chunk,
// chunk CRCs, the data-section CRC, message indexes, chunk indexes, statistics, repeated schemas
// and channels, attachment and metadata indexes, summary offsets and the summary CRC.
//
// Crash safety: with chunking on, messages accumulate in an open chunk that is written when it
// reaches chunk_size_bytes or spans chunk_duration_ns of log time; everything before the open
// chunk is complete on disk (flush_chunks pushes each chunk to the OS), so a crash loses at most
// the open chunk and the streamed reader recovers the rest.

#include <cstdint>
#include <map>
#include <string_view>
#include <functional>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/compression.h"
#include "omni/formats/io.h"
#include "omni/formats/mcap_records.h"

namespace omni::formats {

struct McapWriterOptions {
  std::string profile = "ros2";           // Header profile ("ros2" for ROS 2 bags).
  std::string library = "omnikit";        // Header library.
  bool chunked = true;                    // Messages, schemas and channels go into chunks.
  uint64_t chunk_size_bytes = 4u << 20;   // Close a chunk at this many uncompressed bytes.
  int64_t chunk_duration_ns = 1'000'000'000;  // Close a chunk before it spans more log time (0: off).
  Compression compression = Compression::kZstd;  // Per chunk.
  int compression_level = 1;              // zstd 1..19; lz4 0 (fast) or >= 3 (HC).
  bool flush_chunks = true;               // Flush the sink after each chunk (crash safety).
  bool message_indexes = true;            // MessageIndex records after each chunk.
  bool chunk_indexes = true;              // ChunkIndex records in the summary.
  bool statistics = true;                 // A Statistics record in the summary.
  bool data_crc = true;                   // The DataEnd CRC over the data section (0: not computed; a
                                          // recorder may skip this pass: every chunk keeps its own CRC).
  bool repeat_schemas = true;             // All Schema records again in the summary.
  bool repeat_channels = true;            // All Channel records again in the summary.
  bool attachment_indexes = true;         // AttachmentIndex records in the summary.
  bool metadata_indexes = true;           // MetadataIndex records in the summary.
  bool summary_offsets = true;            // SummaryOffset records for each summary group.

  Status Validate() const;
};

class McapWriter {
 public:
  // The sink must outlive the writer. Nothing is written until Open().
  McapWriter(ByteSink* sink, McapWriterOptions options);
  ~McapWriter();

  // Writes the magic and the Header.
  Status Open();

  // Registers a schema with its own id (> 0). Re-adding an identical schema is a no-op; a different
  // schema under a used id is an error.
  Status AddSchema(const mcap::Schema& schema);
  // Registers a schema under the next free id.
  Result<uint16_t> AddSchema(const std::string& name, const std::string& encoding, const std::string& data);
  // Registers a channel (its schema_id must be 0 or a registered schema).
  Status AddChannel(const mcap::Channel& channel);
  Result<uint16_t> AddChannel(const std::string& topic, const std::string& message_encoding, uint16_t schema_id,
                              const mcap::StringMap& metadata = {});

  // The channel must be registered.
  Status WriteMessage(const mcap::Message& message);
  // The same without building a Message (the payload is copied once, into the chunk).
  Status WriteMessage(uint16_t channel_id, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
                      std::string_view data);
  // The same, with the payload (`size` bytes) written in place by fill(dst): a large message
  // assembled from pieces (an image's CDR header, then its pixels) is copied once, into the chunk.
  Status WriteMessage(uint16_t channel_id, uint32_t sequence, uint64_t log_time, uint64_t publish_time, size_t size,
                      const std::function<void(char* dst)>& fill);
  // Written outside chunks; the CRC is computed here.
  Status WriteAttachment(mcap::Attachment attachment);
  Status WriteMetadata(const mcap::Metadata& metadata);

  // Writes the open chunk now (a recorder calls this on a timer so that a stalled stream does not
  // keep data at risk).
  Status FlushChunk();

  // Writes the open chunk, DataEnd, the summary, the Footer and the closing magic, then closes
  // the sink. The writer accepts nothing afterwards.
  Status Close();

  const mcap::Statistics& statistics() const { return stats_; }
  uint64_t bytes_written() const { return position_; }

 private:
  // Writes bytes and folds them into the data-section CRC (from known_crc when the caller has it).
  Status Emit(std::string_view bytes, const uint32_t* known_crc = nullptr);
  Status EmitRecord(const mcap::Record& record);
  // Appends a record to the open chunk (chunked) or writes it (unchunked).
  Status Append(const mcap::Record& record);

  ByteSink* sink_;
  McapWriterOptions options_;
  bool open_ = false;
  bool closed_ = false;
  uint64_t position_ = 0;
  uint32_t data_crc_ = 0;
  Status sticky_error_;  // After a failed write nothing more is written.

  std::map<uint16_t, mcap::Schema> schemas_;
  std::map<uint16_t, mcap::Channel> channels_;
  mcap::Statistics stats_;

  // The open chunk.
  std::string chunk_buffer_;
  uint64_t chunk_start_time_ = 0;
  uint64_t chunk_end_time_ = 0;
  bool chunk_has_messages_ = false;
  std::map<uint16_t, mcap::MessageIndex> chunk_indexes_;

  std::string compressed_;  // Reused between chunks.

  std::vector<mcap::ChunkIndex> chunk_index_records_;
  std::vector<mcap::AttachmentIndex> attachment_index_records_;
  std::vector<mcap::MetadataIndex> metadata_index_records_;
};

}  // namespace omni::formats
