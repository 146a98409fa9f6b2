#pragma once
// What `omni info` and `omni recover` do, as library calls.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/mcap_writer.h"

namespace omni::formats {

struct TopicInfo {
  std::string topic;
  std::string schema;    // Schema name ("" for schemaless channels).
  std::string encoding;  // Message encoding.
  uint64_t count = 0;
  double rate_hz = 0;  // (count - 1) / (last - first); 0 for fewer than two messages.
  int64_t first_ns = 0;
  int64_t last_ns = 0;
};

struct LogInfo {
  std::string path;
  uint64_t file_size = 0;
  uint64_t message_count = 0;
  int64_t start_ns = 0;
  int64_t end_ns = 0;
  uint64_t chunk_count = 0;
  std::string compression;  // "zstd", "lz4", "none", or "mixed".
  std::vector<TopicInfo> topics;
  bool has_summary = false;  // The file's summary section was usable.
  bool has_rig = false;      // The rig calibration is attached.
  uint64_t frame_sets_complete = 0;
  uint64_t frame_sets_incomplete = 0;
  uint64_t frame_sets_mismatched = 0;
  uint64_t imu_samples = 0;
  uint64_t imu_gaps = 0;  // Intervals longer than 1.5 nominal periods.
  int64_t imu_max_gap_ns = 0;
  bool crc_ok = true;                                             // No CRC mismatch anywhere (when checked).
  bool checked = false;                                           // Every byte read (CRCs, stamps); else from the summary and indexes.
  std::vector<std::pair<std::string, mcap::StringMap>> metadata;  // Metadata records (the recorder's summary).
  std::vector<std::string> problems;

  std::string ToJson() const;  // The `omni info --json` document.
  std::string ToText() const;  // A readable report.
};

struct InspectOptions {
  // Read every byte: the whole log streamed (every CRC validated) and once more in time order
  // (frame sets by their images' header stamps, IMU continuity by the samples' stamps). Without it,
  // an indexed log is described from its summary, chunk indexes, message indexes and metadata
  // alone (milliseconds for any size): counts, rates, chunks, compression; frame sets and IMU gaps
  // from the indexed log times, which OmniKit's writers set to the stamps. A log without a usable
  // summary or message indexes is read whole either way.
  bool check = false;
};

// Problems in the file are reported in LogInfo::problems; the call fails only for files that are
// not MCAP at all or cannot be read.
Result<LogInfo> InspectLog(const std::string& path, const InspectOptions& options = {});

struct RecoverSummary {
  uint64_t messages_saved = 0;
  uint64_t attachments_saved = 0;
  uint64_t metadata_saved = 0;
  int64_t saved_start_ns = 0;
  int64_t saved_end_ns = 0;
  std::vector<McapLostSpan> lost;  // What could not be saved.
  int64_t messages_declared = -1;  // From the damaged file's statistics, when it had them.
  std::vector<std::string> problems;
  std::string compression;        // Of the rebuilt file's chunks ("lz4", "zstd", "none").
  bool compression_kept = false;  // The input's, as found in its first chunk.
  bool anything_lost() const { return !lost.empty() || (messages_declared >= 0 && static_cast<uint64_t>(messages_declared) > messages_saved); }
  std::string ToText() const;
};

// Rebuilds a valid, indexed MCAP file from a damaged one: every record the streamed reader can
// recover, in the original order, under a fresh summary. The output is written to a temporary name
// and moved into place when complete. With keep_compression the chunks are compressed as the
// input's first chunk is (options.compression where it has none), else with options.compression.
Result<RecoverSummary> RecoverLog(const std::string& in_path, const std::string& out_path, const McapWriterOptions& options = {}, bool keep_compression = true);

}  // namespace omni::formats
