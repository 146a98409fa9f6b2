#include "omni/formats/mcap_writer.h"

#include <algorithm>

namespace omni::formats {

using namespace mcap;

Status McapWriterOptions::Validate() const {
  if (chunked && chunk_size_bytes == 0) return InvalidArgumentError("chunk_size_bytes must be positive");
  if (chunk_duration_ns < 0) return InvalidArgumentError("chunk_duration_ns must be >= 0");
  if (compression == Compression::kZstd && (compression_level < 1 || compression_level > 19)) {
    return InvalidArgumentError("zstd compression_level must be in 1..19, got " + std::to_string(compression_level));
  }
  return Status::Ok();
}

McapWriter::McapWriter(ByteSink* sink, McapWriterOptions options) : sink_(sink), options_(std::move(options)) {}

McapWriter::~McapWriter() = default;

Status McapWriter::Emit(std::string_view bytes, const uint32_t* known_crc) {
  if (!sticky_error_.ok()) return sticky_error_;
  Status s = sink_->Write(bytes.data(), bytes.size());
  if (!s.ok()) {
    sticky_error_ = s;
    return s;
  }
  if (options_.data_crc) {
    data_crc_ = known_crc ? Crc32Combine(data_crc_, *known_crc, bytes.size()) : Crc32Update(data_crc_, bytes.data(), bytes.size());
  }
  position_ += bytes.size();
  return Status::Ok();
}

Status McapWriter::EmitRecord(const Record& record) {
  std::string bytes;
  EncodeRecord(record, &bytes);
  return Emit(bytes);
}

Status McapWriter::Open() {
  if (open_ || closed_) return FailedPreconditionError("McapWriter::Open called twice");
  OMNI_RETURN_IF_ERROR(options_.Validate());
  open_ = true;
  OMNI_RETURN_IF_ERROR(Emit(std::string(kMagic, kMagicSize)));
  return EmitRecord(Header{options_.profile, options_.library});
}

Status McapWriter::Append(const Record& record) {
  if (!options_.chunked) return EmitRecord(record);
  EncodeRecord(record, &chunk_buffer_);
  return Status::Ok();
}

Status McapWriter::AddSchema(const Schema& schema) {
  if (!open_ || closed_) return FailedPreconditionError("McapWriter is not open");
  if (schema.id == 0) return InvalidArgumentError("schema id 0 is reserved (no schema)");
  auto it = schemas_.find(schema.id);
  if (it != schemas_.end()) {
    const Schema& s = it->second;
    if (s.name == schema.name && s.encoding == schema.encoding && s.data == schema.data) return Status::Ok();
    return InvalidArgumentError("schema id " + std::to_string(schema.id) + " is already used by '" + s.name + "'");
  }
  schemas_.emplace(schema.id, schema);
  ++stats_.schema_count;
  return Append(schema);
}

Result<uint16_t> McapWriter::AddSchema(const std::string& name, const std::string& encoding, const std::string& data) {
  const uint16_t id = schemas_.empty() ? 1 : static_cast<uint16_t>(schemas_.rbegin()->first + 1);
  if (id == 0) return OutOfRangeError("no schema id left");
  OMNI_RETURN_IF_ERROR(AddSchema(Schema{id, name, encoding, data}));
  return id;
}

Status McapWriter::AddChannel(const Channel& channel) {
  if (!open_ || closed_) return FailedPreconditionError("McapWriter is not open");
  if (channel.schema_id != 0 && schemas_.count(channel.schema_id) == 0) {
    return InvalidArgumentError("channel '" + channel.topic + "' refers to unknown schema " +
                                std::to_string(channel.schema_id));
  }
  auto it = channels_.find(channel.id);
  if (it != channels_.end()) {
    const Channel& c = it->second;
    if (c.topic == channel.topic && c.schema_id == channel.schema_id && c.message_encoding == channel.message_encoding &&
        c.metadata == channel.metadata) {
      return Status::Ok();
    }
    return InvalidArgumentError("channel id " + std::to_string(channel.id) + " is already used by '" + c.topic + "'");
  }
  channels_.emplace(channel.id, channel);
  ++stats_.channel_count;
  return Append(channel);
}

Result<uint16_t> McapWriter::AddChannel(const std::string& topic, const std::string& message_encoding,
                                        uint16_t schema_id, const StringMap& metadata) {
  uint16_t id = 0;
  if (!channels_.empty()) {
    id = static_cast<uint16_t>(channels_.rbegin()->first + 1);
    if (id == 0) return OutOfRangeError("no channel id left");
  }
  OMNI_RETURN_IF_ERROR(AddChannel(Channel{id, schema_id, topic, message_encoding, metadata}));
  return id;
}

Status McapWriter::WriteMessage(const Message& m) {
  return WriteMessage(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data);
}

Status McapWriter::WriteMessage(uint16_t channel_id, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
                                std::string_view data) {
  return WriteMessage(channel_id, sequence, log_time, publish_time, data.size(),
                      [&](char* dst) { std::copy(data.begin(), data.end(), dst); });
}

Status McapWriter::WriteMessage(uint16_t channel_id, uint32_t sequence, uint64_t log_time, uint64_t publish_time, size_t size,
                                const std::function<void(char* dst)>& fill) {
  if (!open_ || closed_) return FailedPreconditionError("McapWriter is not open");
  if (channels_.count(channel_id) == 0) {
    return InvalidArgumentError("message on unknown channel " + std::to_string(channel_id));
  }
  if (options_.chunked && chunk_has_messages_ && options_.chunk_duration_ns > 0) {
    const uint64_t lo = std::min(chunk_start_time_, log_time), hi = std::max(chunk_end_time_, log_time);
    if (hi - lo > static_cast<uint64_t>(options_.chunk_duration_ns)) OMNI_RETURN_IF_ERROR(FlushChunk());
  }
  if (stats_.message_count == 0) {
    stats_.message_start_time = stats_.message_end_time = log_time;
  } else {
    stats_.message_start_time = std::min(stats_.message_start_time, log_time);
    stats_.message_end_time = std::max(stats_.message_end_time, log_time);
  }
  ++stats_.message_count;
  ++stats_.channel_message_counts[channel_id];
  // The Message record, encoded in place: opcode, length, fixed fields, payload.
  std::string* out = &chunk_buffer_;
  std::string unchunked;
  if (!options_.chunked) out = &unchunked;
  const size_t record_offset = out->size();
  out->push_back(static_cast<char>(Opcode::kMessage));
  AppendLittleEndian<uint64_t>(out, 2 + 4 + 8 + 8 + size);
  AppendLittleEndian<uint16_t>(out, channel_id);
  AppendLittleEndian<uint32_t>(out, sequence);
  AppendLittleEndian<uint64_t>(out, log_time);
  AppendLittleEndian<uint64_t>(out, publish_time);
  const size_t payload = out->size();
  out->resize(payload + size);
  fill(out->data() + payload);
  if (!options_.chunked) return Emit(unchunked);
  if (!chunk_has_messages_) {
    chunk_start_time_ = chunk_end_time_ = log_time;
    chunk_has_messages_ = true;
  } else {
    chunk_start_time_ = std::min(chunk_start_time_, log_time);
    chunk_end_time_ = std::max(chunk_end_time_, log_time);
  }
  if (options_.message_indexes) {
    MessageIndex& index = chunk_indexes_[channel_id];
    index.channel_id = channel_id;
    index.records.emplace_back(log_time, record_offset);
  }
  if (chunk_buffer_.size() >= options_.chunk_size_bytes) return FlushChunk();
  return Status::Ok();
}

Status McapWriter::FlushChunk() {
  if (!options_.chunked || chunk_buffer_.empty()) return Status::Ok();
  const std::string compression = McapName(options_.compression);
  std::string_view records = chunk_buffer_;
  if (options_.compression != Compression::kNone) {
    OMNI_RETURN_IF_ERROR(CompressInto(options_.compression, chunk_buffer_, options_.compression_level, &compressed_));
    records = compressed_;
  }
  ChunkIndex index;
  index.message_start_time = chunk_has_messages_ ? chunk_start_time_ : 0;
  index.message_end_time = chunk_has_messages_ ? chunk_end_time_ : 0;
  index.chunk_start_offset = position_;
  index.compression = compression;
  index.compressed_size = records.size();
  index.uncompressed_size = chunk_buffer_.size();
  // The Chunk record is written in two pieces (header fields, then the records as they are) so the
  // payload is never copied into a record buffer.
  std::string head;
  head.push_back(static_cast<char>(Opcode::kChunk));
  AppendLittleEndian<uint64_t>(&head, 8 + 8 + 8 + 4 + 4 + compression.size() + 8 + records.size());
  AppendLittleEndian<uint64_t>(&head, index.message_start_time);
  AppendLittleEndian<uint64_t>(&head, index.message_end_time);
  AppendLittleEndian<uint64_t>(&head, index.uncompressed_size);
  const uint32_t chunk_crc = Crc32(chunk_buffer_.data(), chunk_buffer_.size());
  AppendLittleEndian<uint32_t>(&head, chunk_crc);
  AppendLittleEndian<uint32_t>(&head, static_cast<uint32_t>(compression.size()));
  head += compression;
  AppendLittleEndian<uint64_t>(&head, records.size());
  OMNI_RETURN_IF_ERROR(Emit(head));
  // Uncompressed records are the bytes the chunk CRC covers: no second pass for the data CRC.
  OMNI_RETURN_IF_ERROR(Emit(records, options_.compression == Compression::kNone ? &chunk_crc : nullptr));
  index.chunk_length = position_ - index.chunk_start_offset;
  const uint64_t indexes_start = position_;
  for (auto& [channel_id, mi] : chunk_indexes_) {
    index.message_index_offsets[channel_id] = position_;
    OMNI_RETURN_IF_ERROR(EmitRecord(mi));
  }
  index.message_index_length = position_ - indexes_start;
  chunk_index_records_.push_back(std::move(index));
  ++stats_.chunk_count;

  chunk_buffer_.clear();
  chunk_indexes_.clear();
  chunk_has_messages_ = false;
  if (options_.flush_chunks) {
    Status s = sink_->Flush(false);
    if (!s.ok()) return sticky_error_ = s;
  }
  return Status::Ok();
}

Status McapWriter::WriteAttachment(Attachment a) {
  if (!open_ || closed_) return FailedPreconditionError("McapWriter is not open");
  a.crc = AttachmentCrc(a);
  AttachmentIndex index;
  index.offset = position_;
  index.log_time = a.log_time;
  index.create_time = a.create_time;
  index.data_size = a.data.size();
  index.name = a.name;
  index.media_type = a.media_type;
  OMNI_RETURN_IF_ERROR(EmitRecord(a));
  index.length = position_ - index.offset;
  attachment_index_records_.push_back(std::move(index));
  ++stats_.attachment_count;
  return Status::Ok();
}

Status McapWriter::WriteMetadata(const Metadata& m) {
  if (!open_ || closed_) return FailedPreconditionError("McapWriter is not open");
  MetadataIndex index;
  index.offset = position_;
  index.name = m.name;
  OMNI_RETURN_IF_ERROR(EmitRecord(m));
  index.length = position_ - index.offset;
  metadata_index_records_.push_back(std::move(index));
  ++stats_.metadata_count;
  return Status::Ok();
}

Status McapWriter::Close() {
  if (closed_) return Status::Ok();
  if (!open_) return FailedPreconditionError("McapWriter::Close before Open");
  OMNI_RETURN_IF_ERROR(FlushChunk());
  closed_ = true;
  OMNI_RETURN_IF_ERROR(EmitRecord(DataEnd{data_crc_}));

  // The summary: groups of records, each optionally located by a SummaryOffset.
  const uint64_t summary_start = position_;
  uint32_t summary_crc = 0;
  std::vector<SummaryOffset> offsets;
  auto emit_summary = [&](const Record& r) -> Status {
    std::string bytes;
    EncodeRecord(r, &bytes);
    summary_crc = Crc32Update(summary_crc, bytes.data(), bytes.size());
    return Emit(bytes);
  };
  auto group = [&](Opcode op, auto&& records) -> Status {
    if (records.empty()) return Status::Ok();
    const uint64_t start = position_;
    for (const auto& r : records) OMNI_RETURN_IF_ERROR(emit_summary(r));
    offsets.push_back(SummaryOffset{static_cast<uint8_t>(op), start, position_ - start});
    return Status::Ok();
  };
  std::vector<Schema> schemas;
  std::vector<Channel> channels;
  if (options_.repeat_schemas) for (const auto& [id, s] : schemas_) schemas.push_back(s);
  if (options_.repeat_channels) for (const auto& [id, c] : channels_) channels.push_back(c);
  OMNI_RETURN_IF_ERROR(group(Opcode::kSchema, schemas));
  OMNI_RETURN_IF_ERROR(group(Opcode::kChannel, channels));
  if (options_.statistics) OMNI_RETURN_IF_ERROR(group(Opcode::kStatistics, std::vector<Statistics>{stats_}));
  if (options_.chunk_indexes) OMNI_RETURN_IF_ERROR(group(Opcode::kChunkIndex, chunk_index_records_));
  if (options_.attachment_indexes) OMNI_RETURN_IF_ERROR(group(Opcode::kAttachmentIndex, attachment_index_records_));
  if (options_.metadata_indexes) OMNI_RETURN_IF_ERROR(group(Opcode::kMetadataIndex, metadata_index_records_));
  const bool has_summary = position_ > summary_start;
  uint64_t summary_offset_start = 0;
  if (options_.summary_offsets && !offsets.empty()) {
    summary_offset_start = position_;
    for (const auto& o : offsets) OMNI_RETURN_IF_ERROR(emit_summary(o));
  }
  Footer footer;
  footer.summary_start = has_summary ? summary_start : 0;
  footer.summary_offset_start = summary_offset_start;
  // The footer's CRC covers the summary and the footer's own fields up to summary_crc.
  std::string footer_bytes;
  EncodeRecord(footer, &footer_bytes);
  footer.summary_crc = Crc32Update(summary_crc, footer_bytes.data(), footer_bytes.size() - 4);
  OMNI_RETURN_IF_ERROR(EmitRecord(footer));
  OMNI_RETURN_IF_ERROR(Emit(std::string(kMagic, kMagicSize)));
  Status flushed = sink_->Flush(true);
  Status closed = sink_->Close();
  OMNI_RETURN_IF_ERROR(flushed);
  return closed;
}

}  // namespace omni::formats
