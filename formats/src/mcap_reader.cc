#include "omni/formats/mcap_reader.h"

#include <algorithm>
#include <cstring>
#include <queue>

#include "omni/formats/compression.h"

namespace omni::formats {

using namespace mcap;

namespace {

std::string At(uint64_t offset) { return "byte " + std::to_string(offset) + ": "; }

uint64_t ReadU64(std::string_view s, size_t pos) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(static_cast<uint8_t>(s[pos + i])) << (8 * i);
  return v;
}

// The records of an uncompressed chunk, in order; stops (with a problem) at a truncated record.
struct ChunkRecord {
  uint64_t offset;  // In the uncompressed chunk.
  uint64_t length;  // Prefix included.
  Result<Record> record;
};

std::vector<ChunkRecord> SplitChunk(std::string_view data, uint64_t chunk_offset, std::vector<std::string>* problems) {
  std::vector<ChunkRecord> out;
  size_t pos = 0;
  while (pos < data.size()) {
    if (data.size() - pos < kRecordPrefixSize) {
      problems->push_back(At(chunk_offset) + "chunk content ends inside a record header (offset " + std::to_string(pos) + ")");
      break;
    }
    const uint8_t op = static_cast<uint8_t>(data[pos]);
    const uint64_t len = ReadU64(data, pos + 1);
    if (len > data.size() - pos - kRecordPrefixSize) {
      problems->push_back(At(chunk_offset) + "chunk content ends inside a " + OpcodeName(op) + " record (offset " + std::to_string(pos) + ")");
      break;
    }
    out.push_back({pos, kRecordPrefixSize + len, DecodeRecord(op, std::string_view(data).substr(pos + kRecordPrefixSize, len))});
    pos += kRecordPrefixSize + len;
  }
  return out;
}

// A chunk's records decompressed (into *buffer, which grows only: a caller reusing it chunk after
// chunk neither reallocates nor zero-fills) and checked against the chunk's CRC; an uncompressed
// chunk's records are returned where they lie.
Result<std::string_view> ChunkContent(const ChunkView& chunk, bool validate_crc, std::string* buffer) {
  OMNI_ASSIGN_OR_RETURN(const Compression c, CompressionFromMcapName(chunk.compression));
  std::string_view data = chunk.records;
  if (c != Compression::kNone) {
    OMNI_RETURN_IF_ERROR(DecompressInto(c, chunk.records, chunk.uncompressed_size, buffer));
    data = std::string_view(buffer->data(), chunk.uncompressed_size);
  } else if (data.size() != chunk.uncompressed_size) {
    return DataLossError("uncompressed chunk holds " + std::to_string(data.size()) + " bytes, header says " + std::to_string(chunk.uncompressed_size));
  }
  if (validate_crc && chunk.uncompressed_crc != 0) {
    const uint32_t crc = Crc32(data.data(), data.size());
    if (crc != chunk.uncompressed_crc) {
      return DataLossError("chunk CRC mismatch (stored " + std::to_string(chunk.uncompressed_crc) + ", computed " + std::to_string(crc) + ")");
    }
  }
  return data;
}

// Reads the record at `offset` (prefix + content) when it lies inside [offset, limit).
Status ReadRecordAt(const ByteSource& src, uint64_t offset, uint64_t limit, uint8_t* opcode, std::string* content) {
  std::string prefix;
  if (limit < offset || limit - offset < kRecordPrefixSize) return DataLossError(At(offset) + "no room for a record");
  OMNI_RETURN_IF_ERROR(src.Read(offset, kRecordPrefixSize, &prefix));
  *opcode = static_cast<uint8_t>(prefix[0]);
  const uint64_t len = ReadU64(prefix, 1);
  if (len > limit - offset - kRecordPrefixSize) {
    return DataLossError(At(offset) + OpcodeName(*opcode) + " record of " + std::to_string(len) + " bytes runs past the end of its section");
  }
  return src.Read(offset + kRecordPrefixSize, len, content);
}

Status CheckMagic(const ByteSource& src, uint64_t offset) {
  std::string magic;
  if (src.Size() < offset + kMagicSize) return DataLossError(At(offset) + "missing magic");
  OMNI_RETURN_IF_ERROR(src.Read(offset, kMagicSize, &magic));
  if (std::memcmp(magic.data(), kMagic, kMagicSize) != 0) return DataLossError(At(offset) + "bad magic");
  return Status::Ok();
}

using RecordFn = std::function<Status(const Record&, const McapRecordPosition&)>;

// A record whose length runs past the end of the file: a problem and a lost span (with a cut-off
// chunk's time range where its header survived).
Status NoteCutOffRecord(const ByteSource& src, uint64_t pos, uint8_t op, uint64_t len, McapStreamSummary* summary) {
  const uint64_t size = src.Size();
  summary->problems.push_back(At(pos) + OpcodeName(op) + " record of " + std::to_string(len) + " bytes is cut off (" +
                              std::to_string(size - pos - kRecordPrefixSize) + " bytes left): truncated");
  McapLostSpan lost{pos, size - pos, false, 0, 0, std::string("cut-off ") + OpcodeName(op) + " record"};
  if (op == static_cast<uint8_t>(Opcode::kChunk) && size - pos - kRecordPrefixSize >= 16) {
    std::string times;
    OMNI_RETURN_IF_ERROR(src.Read(pos + kRecordPrefixSize, 16, &times));
    lost.has_time_range = true;
    lost.start_time = ReadU64(times, 0);
    lost.end_time = ReadU64(times, 8);
  }
  summary->lost.push_back(lost);
  return Status::Ok();
}

// The CRCs a record carries (the data section's at DataEnd, an attachment's own); false: the
// record is not delivered.
bool CheckRecordCrc(const Record& record, uint32_t data_crc, uint64_t pos, const McapStreamOptions& options, McapStreamSummary* summary) {
  if (!options.validate_crcs) return true;
  if (const auto* end = std::get_if<DataEnd>(&record)) {
    if (end->data_section_crc != 0 && end->data_section_crc != data_crc) {
      summary->problems.push_back(At(pos) + "data section CRC mismatch (stored " + std::to_string(end->data_section_crc) + ", computed " +
                                  std::to_string(data_crc) + ")");
    }
  } else if (const auto* a = std::get_if<Attachment>(&record)) {
    if (a->crc != 0 && AttachmentCrc(*a) != a->crc) {
      summary->problems.push_back(At(pos) + "attachment '" + a->name + "' CRC mismatch: skipped");
      return false;
    }
  }
  return true;
}

// A chunk's records, each delivered; a damaged chunk (or damaged records in it) counted, its time
// range a lost span.
Status DeliverChunk(const Chunk& chunk, uint64_t pos, uint64_t next, const McapStreamOptions& options, const RecordFn& on_record, McapStreamSummary* summary) {
  std::string buffer;
  const ChunkView view{chunk.message_start_time, chunk.message_end_time, chunk.uncompressed_size, chunk.uncompressed_crc, chunk.compression, chunk.records};
  Result<std::string_view> data = ChunkContent(view, options.validate_crcs, &buffer);
  if (!data.ok()) {
    summary->problems.push_back(At(pos) + "chunk skipped: " + data.status().message());
    ++summary->chunks_damaged;
    summary->lost.push_back({pos, next - pos, true, chunk.message_start_time, chunk.message_end_time, "damaged chunk: " + data.status().message()});
    return Status::Ok();
  }
  std::vector<std::string> chunk_problems;
  const std::vector<ChunkRecord> inner = SplitChunk(*data, pos, &chunk_problems);
  for (const ChunkRecord& r : inner) {
    if (!r.record.ok()) {
      chunk_problems.push_back(At(pos) + "in chunk at offset " + std::to_string(r.offset) + ": " + r.record.status().message());
      continue;
    }
    OMNI_RETURN_IF_ERROR(on_record(*r.record, McapRecordPosition{r.offset, true, pos, r.length}));
    ++summary->records;
    if (std::holds_alternative<Message>(*r.record)) ++summary->messages;
  }
  if (chunk_problems.empty()) {
    ++summary->chunks;
  } else {
    ++summary->chunks_damaged;
    summary->lost.push_back({pos, next - pos, true, chunk.message_start_time, chunk.message_end_time, "damaged chunk content: " + chunk_problems.front()});
    summary->problems.insert(summary->problems.end(), chunk_problems.begin(), chunk_problems.end());
  }
  return Status::Ok();
}

// The footer at pos (its record ends at next): the closing magic, the summary CRC, bytes after.
void CheckFooter(const ByteSource& src, const Footer& footer, uint64_t pos, uint64_t next, const McapStreamOptions& options, McapStreamSummary* summary) {
  const uint64_t size = src.Size();
  Status magic = CheckMagic(src, next);
  if (!magic.ok()) {
    summary->problems.push_back(magic.message() + " after the footer");
  } else {
    summary->has_footer = true;
    summary->end_of_valid_data = next + kMagicSize;
  }
  if (options.validate_crcs && footer.summary_crc != 0) {
    const uint64_t start = footer.summary_start != 0 ? footer.summary_start : pos;
    std::string bytes;
    if (start > pos || !src.Read(start, pos + kRecordPrefixSize + 16 - start, &bytes).ok()) {
      summary->problems.push_back(At(pos) + "footer's summary_start " + std::to_string(footer.summary_start) + " is not before the footer");
    } else if (Crc32(bytes.data(), bytes.size()) != footer.summary_crc) {
      summary->problems.push_back(At(pos) + "summary CRC mismatch");
    }
  }
  if (summary->has_footer && next + kMagicSize < size) {
    summary->problems.push_back(At(next + kMagicSize) + std::to_string(size - next - kMagicSize) + " bytes after the closing magic (ignored)");
  }
}

}  // namespace

Result<McapStreamSummary> ReadMcapStream(const ByteSource& src, const McapStreamOptions& options, const RecordFn& on_record) {
  const uint64_t size = src.Size();
  if (size == 0) return DataLossError(src.Name() + ": empty file (not an MCAP file)");
  {
    Status magic = CheckMagic(src, 0);
    if (!magic.ok()) return DataLossError(src.Name() + ": not an MCAP file (" + magic.message() + ")");
  }
  McapStreamSummary summary;
  uint32_t data_crc = Crc32(kMagic, kMagicSize);
  bool data_section_done = false;
  uint64_t pos = kMagicSize;
  summary.end_of_valid_data = pos;
  std::string prefix, content;
  while (pos < size) {
    if (size - pos < kRecordPrefixSize) {
      summary.problems.push_back(At(pos) + "file ends inside a record header (" + std::to_string(size - pos) + " bytes left): truncated");
      break;
    }
    OMNI_RETURN_IF_ERROR(src.Read(pos, kRecordPrefixSize, &prefix));
    const uint8_t op = static_cast<uint8_t>(prefix[0]);
    const uint64_t len = ReadU64(prefix, 1);
    if (len > size - pos - kRecordPrefixSize) {
      OMNI_RETURN_IF_ERROR(NoteCutOffRecord(src, pos, op, len, &summary));
      break;
    }
    OMNI_RETURN_IF_ERROR(src.Read(pos + kRecordPrefixSize, len, &content));
    const uint64_t next = pos + kRecordPrefixSize + len;
    if (op == static_cast<uint8_t>(Opcode::kDataEnd)) {
      data_section_done = true;
    } else if (!data_section_done) {
      data_crc = Crc32Update(data_crc, prefix.data(), prefix.size());
      data_crc = Crc32Update(data_crc, content.data(), content.size());
    }
    Result<Record> decoded = DecodeRecord(op, content);
    if (!decoded.ok()) {
      summary.problems.push_back(At(pos) + decoded.status().message());
      pos = next;
      continue;
    }
    const Record& record = *decoded;
    if (CheckRecordCrc(record, data_crc, pos, options, &summary)) {
      OMNI_RETURN_IF_ERROR(on_record(record, McapRecordPosition{pos, false, 0, next - pos}));
      ++summary.records;
      if (std::holds_alternative<Message>(record)) ++summary.messages;
    }
    if (const auto* chunk = std::get_if<Chunk>(&record)) OMNI_RETURN_IF_ERROR(DeliverChunk(*chunk, pos, next, options, on_record, &summary));
    summary.end_of_valid_data = next;
    if (const auto* footer = std::get_if<Footer>(&record)) {
      CheckFooter(src, *footer, pos, next, options, &summary);
      break;
    }
    pos = next;
  }
  if (!summary.has_footer && summary.problems.empty()) {
    summary.problems.push_back(At(size) + "file ends without a footer: truncated");
  }
  return summary;
}

// --- Indexed reader ----------------------------------------------------------------------------

Result<std::unique_ptr<McapIndexedReader>> McapIndexedReader::Open(const ByteSource* source) {
  std::unique_ptr<McapIndexedReader> r(new McapIndexedReader(source));
  const uint64_t size = source->Size();
  if (size == 0) return DataLossError(source->Name() + ": empty file (not an MCAP file)");
  {
    Status magic = CheckMagic(*source, 0);
    if (!magic.ok()) return DataLossError(source->Name() + ": not an MCAP file (" + magic.message() + ")");
  }
  uint8_t op;
  std::string content;
  if (ReadRecordAt(*source, kMagicSize, size, &op, &content).ok() && op == static_cast<uint8_t>(Opcode::kHeader)) {
    Result<Record> h = DecodeRecord(op, content);
    if (h.ok()) r->header_ = std::get<Header>(*h);
  } else {
    r->problems_.push_back(At(kMagicSize) + "the first record is not a Header");
  }
  // The tail: Footer record + magic.
  bool summary_ok = false;
  if (size >= kMagicSize * 2 + kFooterRecordSize && CheckMagic(*source, size - kMagicSize).ok()) {
    const uint64_t footer_offset = size - kMagicSize - kFooterRecordSize;
    Status s = ReadRecordAt(*source, footer_offset, size - kMagicSize, &op, &content);
    if (s.ok() && op == static_cast<uint8_t>(Opcode::kFooter)) {
      Result<Record> f = DecodeRecord(op, content);
      if (f.ok()) {
        const Footer footer = std::get<Footer>(*f);
        if (footer.summary_start != 0) {
          Status loaded = r->LoadSummary(footer, footer_offset);
          if (loaded.ok()) {
            summary_ok = true;
          } else if (loaded.code() != StatusCode::kNotFound) {
            // A damaged summary is a problem; a summary that merely lacks an optional index (the
            // writer chose not to write chunk indexes) is not.
            r->problems_.push_back(loaded.message() + "; indexing by a scan instead");
          }
        }
      }
    }
  } else {
    r->problems_.push_back(source->Name() + ": no footer (truncated or unfinished file); indexing by a scan");
  }
  if (!summary_ok) OMNI_RETURN_IF_ERROR(r->Scan());
  return r;
}

Status McapIndexedReader::LoadSummary(const Footer& footer, uint64_t footer_offset) {
  if (footer.summary_start < kMagicSize || footer.summary_start > footer_offset) {
    return DataLossError("footer's summary_start " + std::to_string(footer.summary_start) + " is outside the file");
  }
  std::string summary;
  OMNI_RETURN_IF_ERROR(source_->Read(footer.summary_start, footer_offset - footer.summary_start, &summary));
  if (footer.summary_crc != 0) {
    std::string footer_fields;
    OMNI_RETURN_IF_ERROR(source_->Read(footer_offset, kRecordPrefixSize + 16, &footer_fields));
    const uint32_t crc = Crc32Update(Crc32(summary.data(), summary.size()), footer_fields.data(), footer_fields.size());
    if (crc != footer.summary_crc) return DataLossError("summary CRC mismatch");
  }
  BufferSource view(std::move(summary));
  const uint64_t end = view.Size();
  uint64_t pos = 0;
  uint8_t op;
  std::string content;
  while (pos < end) {
    OMNI_RETURN_IF_ERROR(ReadRecordAt(view, pos, end, &op, &content));
    pos += kRecordPrefixSize + content.size();
    Result<Record> rec = DecodeRecord(op, content);
    if (!rec.ok()) return rec.status().WithContext("summary");
    if (auto* s = std::get_if<Schema>(&*rec))
      schemas_[s->id] = std::move(*s);
    else if (auto* c = std::get_if<Channel>(&*rec))
      channels_[c->id] = std::move(*c);
    else if (auto* st = std::get_if<Statistics>(&*rec))
      statistics_ = std::move(*st);
    else if (auto* ci = std::get_if<ChunkIndex>(&*rec))
      chunk_indexes_.push_back(std::move(*ci));
    else if (auto* ai = std::get_if<AttachmentIndex>(&*rec))
      attachment_indexes_.push_back(std::move(*ai));
    else if (auto* mi = std::get_if<MetadataIndex>(&*rec))
      metadata_indexes_.push_back(std::move(*mi));
  }
  // Without chunk indexes the messages (if any) cannot be located from the summary.
  const bool may_have_messages = !statistics_ || statistics_->message_count > 0;
  if (chunk_indexes_.empty() && may_have_messages) return NotFoundError("summary has no chunk index");
  if (statistics_ && statistics_->chunk_count != chunk_indexes_.size()) {
    return DataLossError("summary lists " + std::to_string(chunk_indexes_.size()) + " chunk indexes, statistics say " +
                         std::to_string(statistics_->chunk_count));
  }
  used_summary_ = true;
  return Status::Ok();
}

Status McapIndexedReader::Scan() {
  schemas_.clear();
  channels_.clear();
  statistics_.reset();
  chunk_indexes_.clear();
  attachment_indexes_.clear();
  metadata_indexes_.clear();
  loose_messages_.clear();
  auto on_record = [&](const Record& rec, const McapRecordPosition& where) -> Status {
    if (auto* s = std::get_if<Schema>(&rec)) {
      schemas_[s->id] = *s;
    } else if (auto* c = std::get_if<Channel>(&rec)) {
      channels_[c->id] = *c;
    } else if (auto* m = std::get_if<Message>(&rec)) {
      if (!where.in_chunk) loose_messages_.emplace_back(m->log_time, where.offset);
    } else if (auto* ch = std::get_if<Chunk>(&rec)) {
      ChunkIndex ci;
      ci.message_start_time = ch->message_start_time;
      ci.message_end_time = ch->message_end_time;
      ci.chunk_start_offset = where.offset;
      ci.chunk_length = where.length;
      ci.compression = ch->compression;
      ci.compressed_size = ch->records.size();
      ci.uncompressed_size = ch->uncompressed_size;
      chunk_indexes_.push_back(ci);
    } else if (auto* a = std::get_if<Attachment>(&rec)) {
      attachment_indexes_.push_back({where.offset, where.length, a->log_time, a->create_time, a->data.size(), a->name, a->media_type});
    } else if (auto* md = std::get_if<Metadata>(&rec)) {
      metadata_indexes_.push_back({where.offset, where.length, md->name});
    } else if (auto* st = std::get_if<Statistics>(&rec)) {
      statistics_ = *st;
    }
    return Status::Ok();
  };
  OMNI_ASSIGN_OR_RETURN(const McapStreamSummary summary, ReadMcapStream(*source_, McapStreamOptions{}, on_record));
  for (const std::string& p : summary.problems) problems_.push_back(p);
  // Chunks that failed to decode cannot be read later either.
  used_summary_ = false;
  return Status::Ok();
}

Status McapIndexedReader::ReadChunk(const ChunkIndex& index, std::vector<std::pair<uint64_t, Message>>* messages) const {
  // The file's bytes and the decompressed records in buffers this thread reuses chunk after chunk
  // (no allocation, no zero-fill, no copy of the compressed bytes); the messages are copied out.
  thread_local std::string content, decompressed;
  uint8_t op;
  OMNI_RETURN_IF_ERROR(ReadRecordAt(*source_, index.chunk_start_offset, index.chunk_start_offset + index.chunk_length, &op, &content));
  if (op != static_cast<uint8_t>(Opcode::kChunk)) {
    return DataLossError(At(index.chunk_start_offset) + "chunk index points at a " + OpcodeName(op) + " record");
  }
  OMNI_ASSIGN_OR_RETURN(const ChunkView chunk, DecodeChunkView(content));
  Result<std::string_view> data = ChunkContent(chunk, /*validate_crc=*/true, &decompressed);
  if (!data.ok()) return data.status().WithContext(At(index.chunk_start_offset) + "chunk");
  std::vector<std::string> problems;
  for (ChunkRecord& r : SplitChunk(*data, index.chunk_start_offset, &problems)) {
    if (!r.record.ok()) return r.record.status().WithContext(At(index.chunk_start_offset) + "chunk");
    if (auto* s = std::get_if<Schema>(&*r.record))
      schemas_[s->id] = *s;
    else if (auto* c = std::get_if<Channel>(&*r.record))
      channels_[c->id] = *c;
    else if (auto* m = std::get_if<Message>(&*r.record))
      messages->emplace_back(r.offset, std::move(*m));
  }
  if (!problems.empty()) return DataLossError(problems.front());
  return Status::Ok();
}

Result<std::vector<MessageIndex>> McapIndexedReader::ReadMessageIndexes(const ChunkIndex& index) const {
  std::vector<MessageIndex> out;
  if (index.message_index_length == 0) return out;
  const uint64_t begin = index.chunk_start_offset + index.chunk_length;
  if (begin < index.chunk_start_offset || index.message_index_length > source_->Size() || begin > source_->Size() - index.message_index_length) {
    return DataLossError(At(index.chunk_start_offset) + "chunk's message indexes lie outside the file");
  }
  std::string bytes;
  OMNI_RETURN_IF_ERROR(source_->Read(begin, index.message_index_length, &bytes));
  std::vector<std::string> problems;
  for (ChunkRecord& r : SplitChunk(bytes, begin, &problems)) {
    if (!r.record.ok()) return r.record.status().WithContext(At(begin + r.offset) + "message index");
    if (auto* m = std::get_if<MessageIndex>(&*r.record)) out.push_back(std::move(*m));
  }
  if (!problems.empty()) return DataLossError(problems.front());
  return out;
}

Status McapIndexedReader::ReadMessages(const MessageFilter& filter, const std::function<Status(const Channel&, const Message&)>& fn) const {
  struct Pending {
    uint64_t log_time;
    uint64_t file_offset;  // Chunk offset (or message offset for loose messages).
    uint64_t inner_offset;
    Message message;
    bool operator>(const Pending& o) const { return std::tie(log_time, file_offset, inner_offset) > std::tie(o.log_time, o.file_offset, o.inner_offset); }
  };
  std::priority_queue<Pending, std::vector<Pending>, std::greater<Pending>> heap;
  auto wanted = [&](const Message& m) -> Result<bool> {
    if (m.log_time < filter.start_time || m.log_time >= filter.end_time) return false;
    auto it = channels_.find(m.channel_id);
    if (it == channels_.end()) return DataLossError("message on channel " + std::to_string(m.channel_id) + " with no Channel record");
    return filter.topics.empty() || filter.topics.count(it->second.topic) > 0;
  };
  auto emit = [&](const Pending& p) { return fn(channels_.at(p.message.channel_id), p.message); };

  // Messages outside chunks (unchunked files): read them all up front.
  for (const auto& [t, offset] : loose_messages_) {
    if (t < filter.start_time || t >= filter.end_time) continue;
    uint8_t op;
    std::string content;
    OMNI_RETURN_IF_ERROR(ReadRecordAt(*source_, offset, source_->Size(), &op, &content));
    OMNI_ASSIGN_OR_RETURN(Record rec, DecodeRecord(op, content));
    Message& m = std::get<Message>(rec);
    OMNI_ASSIGN_OR_RETURN(const bool keep, wanted(m));
    if (keep) heap.push(Pending{m.log_time, offset, 0, std::move(m)});
  }
  std::vector<const ChunkIndex*> chunks;
  for (const ChunkIndex& ci : chunk_indexes_) {
    if (ci.message_end_time >= filter.start_time && ci.message_start_time < filter.end_time) chunks.push_back(&ci);
  }
  std::sort(chunks.begin(), chunks.end(), [](const ChunkIndex* a, const ChunkIndex* b) {
    return std::tie(a->message_start_time, a->chunk_start_offset) < std::tie(b->message_start_time, b->chunk_start_offset);
  });
  for (const ChunkIndex* ci : chunks) {
    // Everything earlier than this chunk's first message is final.
    while (!heap.empty() && heap.top().log_time < ci->message_start_time) {
      OMNI_RETURN_IF_ERROR(emit(heap.top()));
      heap.pop();
    }
    std::vector<std::pair<uint64_t, Message>> messages;
    OMNI_RETURN_IF_ERROR(ReadChunk(*ci, &messages));
    for (auto& [inner, m] : messages) {
      OMNI_ASSIGN_OR_RETURN(const bool keep, wanted(m));
      if (keep) heap.push(Pending{m.log_time, ci->chunk_start_offset, inner, std::move(m)});
    }
  }
  while (!heap.empty()) {
    OMNI_RETURN_IF_ERROR(emit(heap.top()));
    heap.pop();
  }
  return Status::Ok();
}

namespace {

// Reads and decodes the record an index entry points at, which must be of type T.
template <typename T>
Result<T> ReadIndexed(const ByteSource& src, uint64_t offset, uint64_t length, const char* what) {
  uint8_t op;
  std::string content;
  OMNI_RETURN_IF_ERROR(ReadRecordAt(src, offset, offset + length, &op, &content));
  OMNI_ASSIGN_OR_RETURN(Record rec, DecodeRecord(op, content));
  T* r = std::get_if<T>(&rec);
  if (r == nullptr) return DataLossError(At(offset) + what + " index points at a " + OpcodeName(op) + " record");
  return std::move(*r);
}

}  // namespace

Result<Attachment> McapIndexedReader::ReadAttachment(const AttachmentIndex& index) const {
  OMNI_ASSIGN_OR_RETURN(Attachment a, ReadIndexed<Attachment>(*source_, index.offset, index.length, "attachment"));
  if (a.crc != 0 && AttachmentCrc(a) != a.crc) return DataLossError(At(index.offset) + "attachment '" + a.name + "' CRC mismatch");
  return a;
}

Result<Metadata> McapIndexedReader::ReadMetadata(const MetadataIndex& index) const {
  return ReadIndexed<Metadata>(*source_, index.offset, index.length, "metadata");
}

}  // namespace omni::formats
