#include "omni/formats/mcap_records.h"

#include <cstring>
#include <optional>

#include "omni/formats/io.h"

namespace omni::formats::mcap {
namespace {

// --- Encoding -------------------------------------------------------------------------------

template <typename T>
void Put(std::string* out, T v) {
  AppendLittleEndian(out, v);
}
void PutStr(std::string* out, const std::string& s) {
  Put<uint32_t>(out, static_cast<uint32_t>(s.size()));
  out->append(s);
}
void PutBytes64(std::string* out, const std::string& s) {
  Put<uint64_t>(out, s.size());
  out->append(s);
}
void PutStringMap(std::string* out, const StringMap& m) {
  uint32_t len = 0;
  for (const auto& [k, v] : m) len += 8 + static_cast<uint32_t>(k.size() + v.size());
  Put<uint32_t>(out, len);
  for (const auto& [k, v] : m) {
    PutStr(out, k);
    PutStr(out, v);
  }
}
void PutU16U64Map(std::string* out, const std::map<uint16_t, uint64_t>& m) {
  Put<uint32_t>(out, static_cast<uint32_t>(m.size() * 10));
  for (const auto& [k, v] : m) {
    Put<uint16_t>(out, k);
    Put<uint64_t>(out, v);
  }
}

void EncodeContent(const Header& r, std::string* o) {
  PutStr(o, r.profile);
  PutStr(o, r.library);
}
void EncodeContent(const Footer& r, std::string* o) {
  Put<uint64_t>(o, r.summary_start);
  Put<uint64_t>(o, r.summary_offset_start);
  Put<uint32_t>(o, r.summary_crc);
}
void EncodeContent(const Schema& r, std::string* o) {
  Put<uint16_t>(o, r.id);
  PutStr(o, r.name);
  PutStr(o, r.encoding);
  PutStr(o, r.data);
}
void EncodeContent(const Channel& r, std::string* o) {
  Put<uint16_t>(o, r.id);
  Put<uint16_t>(o, r.schema_id);
  PutStr(o, r.topic);
  PutStr(o, r.message_encoding);
  PutStringMap(o, r.metadata);
}
void EncodeContent(const Message& r, std::string* o) {
  Put<uint16_t>(o, r.channel_id);
  Put<uint32_t>(o, r.sequence);
  Put<uint64_t>(o, r.log_time);
  Put<uint64_t>(o, r.publish_time);
  o->append(r.data);
}
void EncodeContent(const Chunk& r, std::string* o) {
  Put<uint64_t>(o, r.message_start_time);
  Put<uint64_t>(o, r.message_end_time);
  Put<uint64_t>(o, r.uncompressed_size);
  Put<uint32_t>(o, r.uncompressed_crc);
  PutStr(o, r.compression);
  PutBytes64(o, r.records);
}
void EncodeContent(const MessageIndex& r, std::string* o) {
  Put<uint16_t>(o, r.channel_id);
  Put<uint32_t>(o, static_cast<uint32_t>(r.records.size() * 16));
  for (const auto& [t, off] : r.records) {
    Put<uint64_t>(o, t);
    Put<uint64_t>(o, off);
  }
}
void EncodeContent(const ChunkIndex& r, std::string* o) {
  Put<uint64_t>(o, r.message_start_time);
  Put<uint64_t>(o, r.message_end_time);
  Put<uint64_t>(o, r.chunk_start_offset);
  Put<uint64_t>(o, r.chunk_length);
  PutU16U64Map(o, r.message_index_offsets);
  Put<uint64_t>(o, r.message_index_length);
  PutStr(o, r.compression);
  Put<uint64_t>(o, r.compressed_size);
  Put<uint64_t>(o, r.uncompressed_size);
}
void EncodeAttachmentFields(const Attachment& r, std::string* o) {
  Put<uint64_t>(o, r.log_time);
  Put<uint64_t>(o, r.create_time);
  PutStr(o, r.name);
  PutStr(o, r.media_type);
  PutBytes64(o, r.data);
}
void EncodeContent(const Attachment& r, std::string* o) {
  EncodeAttachmentFields(r, o);
  Put<uint32_t>(o, r.crc);
}
void EncodeContent(const AttachmentIndex& r, std::string* o) {
  Put<uint64_t>(o, r.offset);
  Put<uint64_t>(o, r.length);
  Put<uint64_t>(o, r.log_time);
  Put<uint64_t>(o, r.create_time);
  Put<uint64_t>(o, r.data_size);
  PutStr(o, r.name);
  PutStr(o, r.media_type);
}
void EncodeContent(const Statistics& r, std::string* o) {
  Put<uint64_t>(o, r.message_count);
  Put<uint16_t>(o, r.schema_count);
  Put<uint32_t>(o, r.channel_count);
  Put<uint32_t>(o, r.attachment_count);
  Put<uint32_t>(o, r.metadata_count);
  Put<uint32_t>(o, r.chunk_count);
  Put<uint64_t>(o, r.message_start_time);
  Put<uint64_t>(o, r.message_end_time);
  PutU16U64Map(o, r.channel_message_counts);
}
void EncodeContent(const Metadata& r, std::string* o) {
  PutStr(o, r.name);
  PutStringMap(o, r.metadata);
}
void EncodeContent(const MetadataIndex& r, std::string* o) {
  Put<uint64_t>(o, r.offset);
  Put<uint64_t>(o, r.length);
  PutStr(o, r.name);
}
void EncodeContent(const SummaryOffset& r, std::string* o) {
  Put<uint8_t>(o, r.group_opcode);
  Put<uint64_t>(o, r.group_start);
  Put<uint64_t>(o, r.group_length);
}
void EncodeContent(const DataEnd& r, std::string* o) { Put<uint32_t>(o, r.data_section_crc); }
void EncodeContent(const UnknownRecord& r, std::string* o) { o->append(r.content); }

// --- Decoding -------------------------------------------------------------------------------

// Bounds-checked reads over a record's content; the first failure names the field.
class Cursor {
 public:
  Cursor(std::string_view data, const char* record) : data_(data), record_(record) {}

  template <typename T>
  T Get(const char* field) {
    T v = 0;
    if (!Need(sizeof(T), field)) return v;
    uint64_t x = 0;
    for (size_t i = 0; i < sizeof(T); ++i) x |= static_cast<uint64_t>(static_cast<uint8_t>(data_[pos_ + i])) << (8 * i);
    pos_ += sizeof(T);
    return static_cast<T>(x);
  }
  std::string Str(const char* field) { return Take(Get<uint32_t>(field), field); }
  std::string Bytes64(const char* field) { return Take(Get<uint64_t>(field), field); }
  std::string_view View64(const char* field) {
    const uint64_t n = Get<uint64_t>(field);
    if (!Need(n, field)) return {};
    const std::string_view v = data_.substr(pos_, n);
    pos_ += n;
    return v;
  }
  std::string Rest() {
    std::string s(data_.substr(std::min(pos_, data_.size())));
    pos_ = data_.size();
    return s;
  }
  StringMap Map(const char* field) {
    StringMap m;
    const uint32_t len = Get<uint32_t>(field);
    if (!Need(len, field)) return m;
    Cursor inner(data_.substr(pos_, len), record_);
    while (inner.ok() && inner.pos_ < len) {
      std::string k = inner.Str(field);
      std::string v = inner.Str(field);
      if (inner.ok()) m.emplace(std::move(k), std::move(v));
    }
    if (!inner.ok()) Fail(field);
    pos_ += len;
    return m;
  }
  std::map<uint16_t, uint64_t> U16U64Map(const char* field) {
    std::map<uint16_t, uint64_t> m;
    const uint32_t len = Get<uint32_t>(field);
    if (!Need(len, field)) return m;
    if (len % 10 != 0) {
      Fail(field);
      return m;
    }
    for (uint32_t i = 0; i < len / 10; ++i) {
      const uint16_t k = Get<uint16_t>(field);
      m[k] = Get<uint64_t>(field);
    }
    return m;
  }
  std::vector<std::pair<uint64_t, uint64_t>> PairArray(const char* field) {
    std::vector<std::pair<uint64_t, uint64_t>> v;
    const uint32_t len = Get<uint32_t>(field);
    if (!Need(len, field)) return v;
    if (len % 16 != 0) {
      Fail(field);
      return v;
    }
    v.reserve(len / 16);
    for (uint32_t i = 0; i < len / 16; ++i) {
      const uint64_t t = Get<uint64_t>(field);
      v.emplace_back(t, Get<uint64_t>(field));
    }
    return v;
  }
  size_t position() const { return pos_; }
  bool ok() const { return error_ == nullptr; }
  Status status() const {
    if (ok()) return Status::Ok();
    return DataLossError(std::string(record_) + " record: field '" + error_ + "' runs past the end of the record (" + std::to_string(data_.size()) + " bytes)");
  }

 private:
  bool Need(uint64_t n, const char* field) {
    if (!ok()) return false;
    if (n > data_.size() - pos_) {
      Fail(field);
      return false;
    }
    return true;
  }
  std::string Take(uint64_t n, const char* field) {
    if (!Need(n, field)) return {};
    std::string s(data_.substr(pos_, n));
    pos_ += n;
    return s;
  }
  void Fail(const char* field) {
    if (ok()) error_ = field;
  }

  std::string_view data_;
  const char* record_;
  size_t pos_ = 0;
  const char* error_ = nullptr;
};

template <typename R>
Result<Record> Done(const Cursor& c, R r) {
  if (!c.ok()) return c.status();
  return Record(std::move(r));
}

}  // namespace

const char* OpcodeName(uint8_t op) {
  static const char* kNames[] = {"Unknown",    "Header",     "Footer",          "Schema",     "Channel",  "Message",       "Chunk",         "MessageIndex",
                                 "ChunkIndex", "Attachment", "AttachmentIndex", "Statistics", "Metadata", "MetadataIndex", "SummaryOffset", "DataEnd"};
  return op >= 1 && op <= 0x0F ? kNames[op] : kNames[0];
}

uint8_t OpcodeOf(const Record& record) {
  if (const auto* u = std::get_if<UnknownRecord>(&record)) return u->opcode;
  return static_cast<uint8_t>(record.index() + 1);  // Variant order follows the opcodes.
}

void EncodeRecord(const Record& record, std::string* out) {
  out->push_back(static_cast<char>(OpcodeOf(record)));
  const size_t len_pos = out->size();
  Put<uint64_t>(out, 0);
  const size_t start = out->size();
  std::visit([out](const auto& r) { EncodeContent(r, out); }, record);
  const uint64_t len = out->size() - start;
  for (int i = 0; i < 8; ++i) (*out)[len_pos + i] = static_cast<char>((len >> (8 * i)) & 0xFF);
}

uint32_t AttachmentCrc(const Attachment& a) {
  std::string fields;
  EncodeAttachmentFields(a, &fields);
  return Crc32(fields.data(), fields.size());
}

Result<ChunkView> DecodeChunkView(std::string_view content) {
  Cursor c(content, OpcodeName(static_cast<uint8_t>(Opcode::kChunk)));
  ChunkView r;
  r.message_start_time = c.Get<uint64_t>("message_start_time");
  r.message_end_time = c.Get<uint64_t>("message_end_time");
  r.uncompressed_size = c.Get<uint64_t>("uncompressed_size");
  r.uncompressed_crc = c.Get<uint32_t>("uncompressed_crc");
  r.compression = c.Str("compression");
  r.records = c.View64("records");
  if (!c.ok()) return c.status();
  return r;
}

namespace {

// The records of the data section (and the Metadata and Message Index records beside chunks);
// nullopt for another opcode.
std::optional<Result<Record>> DecodeDataRecord(Opcode op, Cursor& c, std::string_view content) {
  switch (op) {
    case Opcode::kHeader: {
      Header r;
      r.profile = c.Str("profile");
      r.library = c.Str("library");
      return Done(c, std::move(r));
    }
    case Opcode::kFooter: {
      Footer r;
      r.summary_start = c.Get<uint64_t>("summary_start");
      r.summary_offset_start = c.Get<uint64_t>("summary_offset_start");
      r.summary_crc = c.Get<uint32_t>("summary_crc");
      return Done(c, r);
    }
    case Opcode::kSchema: {
      Schema r;
      r.id = c.Get<uint16_t>("id");
      r.name = c.Str("name");
      r.encoding = c.Str("encoding");
      r.data = c.Str("data");
      return Done(c, std::move(r));
    }
    case Opcode::kChannel: {
      Channel r;
      r.id = c.Get<uint16_t>("id");
      r.schema_id = c.Get<uint16_t>("schema_id");
      r.topic = c.Str("topic");
      r.message_encoding = c.Str("message_encoding");
      r.metadata = c.Map("metadata");
      return Done(c, std::move(r));
    }
    case Opcode::kMessage: {
      Message r;
      r.channel_id = c.Get<uint16_t>("channel_id");
      r.sequence = c.Get<uint32_t>("sequence");
      r.log_time = c.Get<uint64_t>("log_time");
      r.publish_time = c.Get<uint64_t>("publish_time");
      if (c.ok()) r.data = c.Rest();  // A Message's data runs to the end of the record.
      return Done(c, std::move(r));
    }
    case Opcode::kChunk: {
      OMNI_ASSIGN_OR_RETURN(ChunkView v, DecodeChunkView(content));
      Chunk r;
      r.message_start_time = v.message_start_time;
      r.message_end_time = v.message_end_time;
      r.uncompressed_size = v.uncompressed_size;
      r.uncompressed_crc = v.uncompressed_crc;
      r.compression = std::move(v.compression);
      r.records = std::string(v.records);
      return Record(std::move(r));
    }
    case Opcode::kMessageIndex: {
      MessageIndex r;
      r.channel_id = c.Get<uint16_t>("channel_id");
      r.records = c.PairArray("records");
      return Done(c, std::move(r));
    }
    case Opcode::kAttachment: {
      Attachment r;
      r.log_time = c.Get<uint64_t>("log_time");
      r.create_time = c.Get<uint64_t>("create_time");
      r.name = c.Str("name");
      r.media_type = c.Str("media_type");
      r.data = c.Bytes64("data");
      r.crc = c.Get<uint32_t>("crc");
      return Done(c, std::move(r));
    }
    case Opcode::kMetadata: {
      Metadata r;
      r.name = c.Str("name");
      r.metadata = c.Map("metadata");
      return Done(c, std::move(r));
    }
    case Opcode::kDataEnd: {
      DataEnd r;
      r.data_section_crc = c.Get<uint32_t>("data_section_crc");
      return Done(c, r);
    }
    default:
      return std::nullopt;
  }
}

// The summary section's index and statistics records; nullopt for another opcode.
std::optional<Result<Record>> DecodeSummaryRecord(Opcode op, Cursor& c) {
  switch (op) {
    case Opcode::kChunkIndex: {
      ChunkIndex r;
      r.message_start_time = c.Get<uint64_t>("message_start_time");
      r.message_end_time = c.Get<uint64_t>("message_end_time");
      r.chunk_start_offset = c.Get<uint64_t>("chunk_start_offset");
      r.chunk_length = c.Get<uint64_t>("chunk_length");
      r.message_index_offsets = c.U16U64Map("message_index_offsets");
      r.message_index_length = c.Get<uint64_t>("message_index_length");
      r.compression = c.Str("compression");
      r.compressed_size = c.Get<uint64_t>("compressed_size");
      r.uncompressed_size = c.Get<uint64_t>("uncompressed_size");
      return Done(c, std::move(r));
    }
    case Opcode::kAttachmentIndex: {
      AttachmentIndex r;
      r.offset = c.Get<uint64_t>("offset");
      r.length = c.Get<uint64_t>("length");
      r.log_time = c.Get<uint64_t>("log_time");
      r.create_time = c.Get<uint64_t>("create_time");
      r.data_size = c.Get<uint64_t>("data_size");
      r.name = c.Str("name");
      r.media_type = c.Str("media_type");
      return Done(c, std::move(r));
    }
    case Opcode::kStatistics: {
      Statistics r;
      r.message_count = c.Get<uint64_t>("message_count");
      r.schema_count = c.Get<uint16_t>("schema_count");
      r.channel_count = c.Get<uint32_t>("channel_count");
      r.attachment_count = c.Get<uint32_t>("attachment_count");
      r.metadata_count = c.Get<uint32_t>("metadata_count");
      r.chunk_count = c.Get<uint32_t>("chunk_count");
      r.message_start_time = c.Get<uint64_t>("message_start_time");
      r.message_end_time = c.Get<uint64_t>("message_end_time");
      r.channel_message_counts = c.U16U64Map("channel_message_counts");
      return Done(c, std::move(r));
    }
    case Opcode::kMetadataIndex: {
      MetadataIndex r;
      r.offset = c.Get<uint64_t>("offset");
      r.length = c.Get<uint64_t>("length");
      r.name = c.Str("name");
      return Done(c, std::move(r));
    }
    case Opcode::kSummaryOffset: {
      SummaryOffset r;
      r.group_opcode = c.Get<uint8_t>("group_opcode");
      r.group_start = c.Get<uint64_t>("group_start");
      r.group_length = c.Get<uint64_t>("group_length");
      return Done(c, r);
    }
    default:
      return std::nullopt;
  }
}

}  // namespace

Result<Record> DecodeRecord(uint8_t opcode, std::string_view content) {
  Cursor c(content, OpcodeName(opcode));
  const Opcode op = static_cast<Opcode>(opcode);
  if (std::optional<Result<Record>> r = DecodeDataRecord(op, c, content)) return std::move(*r);
  if (std::optional<Result<Record>> r = DecodeSummaryRecord(op, c)) return std::move(*r);
  return Record(UnknownRecord{opcode, std::string(content)});
}

}  // namespace omni::formats::mcap
