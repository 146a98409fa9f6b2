// The official MCAP conformance suite (../shared/data/mcap_conformance, 416 files):
// - the streamed reader's records equal <name>.json's records (chunks expanded inline, Chunk and
//   MessageIndex records left out),
// - the indexed reader's schemas, channels, messages (in log-time order) and statistics equal
//   those of the same JSON,
// - the writer, given the JSON's records and the features in its meta, reproduces <name>.mcap
//   byte for byte (all files but the `pad` variants, which no writer produces).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/formats/log_tools.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/mcap_writer.h"
#include "test_data.h"

namespace omni::formats {
namespace {

using json = nlohmann::json;
using namespace mcap;

const std::string kSuite = testing::SharedData("mcap_conformance/data");

// --- Records as the suite's JSON ----------------------------------------------------------------

json Bytes(const std::string& s) {
  json a = json::array();
  for (unsigned char c : s) a.push_back(std::to_string(c));
  return a;
}
json Map(const StringMap& m) {
  json o = json::object();
  for (const auto& [k, v] : m) o[k] = v;
  return o;
}
json Map(const std::map<uint16_t, uint64_t>& m) {
  json o = json::object();
  for (const auto& [k, v] : m) o[std::to_string(k)] = std::to_string(v);
  return o;
}
template <typename T>
json Num(T v) { return std::to_string(v); }

json Fields(std::vector<std::pair<std::string, json>> f) {
  std::sort(f.begin(), f.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  json arr = json::array();
  for (auto& [k, v] : f) arr.push_back(json::array({k, v}));
  return arr;
}

json ToJson(const Record& rec) {
  json fields;
  std::string type = OpcodeName(OpcodeOf(rec));
  if (auto* r = std::get_if<Header>(&rec)) fields = Fields({{"profile", r->profile}, {"library", r->library}});
  else if (auto* r = std::get_if<Footer>(&rec)) fields = Fields({{"summary_start", Num(r->summary_start)}, {"summary_offset_start", Num(r->summary_offset_start)}, {"summary_crc", Num(r->summary_crc)}});
  else if (auto* r = std::get_if<Schema>(&rec)) fields = Fields({{"id", Num(r->id)}, {"name", r->name}, {"encoding", r->encoding}, {"data", Bytes(r->data)}});
  else if (auto* r = std::get_if<Channel>(&rec)) fields = Fields({{"id", Num(r->id)}, {"schema_id", Num(r->schema_id)}, {"topic", r->topic}, {"message_encoding", r->message_encoding}, {"metadata", Map(r->metadata)}});
  else if (auto* r = std::get_if<Message>(&rec)) fields = Fields({{"channel_id", Num(r->channel_id)}, {"sequence", Num(r->sequence)}, {"log_time", Num(r->log_time)}, {"publish_time", Num(r->publish_time)}, {"data", Bytes(r->data)}});
  else if (auto* r = std::get_if<ChunkIndex>(&rec)) fields = Fields({{"message_start_time", Num(r->message_start_time)}, {"message_end_time", Num(r->message_end_time)}, {"chunk_start_offset", Num(r->chunk_start_offset)}, {"chunk_length", Num(r->chunk_length)}, {"message_index_offsets", Map(r->message_index_offsets)}, {"message_index_length", Num(r->message_index_length)}, {"compression", r->compression}, {"compressed_size", Num(r->compressed_size)}, {"uncompressed_size", Num(r->uncompressed_size)}});
  else if (auto* r = std::get_if<Attachment>(&rec)) fields = Fields({{"log_time", Num(r->log_time)}, {"create_time", Num(r->create_time)}, {"name", r->name}, {"media_type", r->media_type}, {"data", Bytes(r->data)}});
  else if (auto* r = std::get_if<AttachmentIndex>(&rec)) fields = Fields({{"offset", Num(r->offset)}, {"length", Num(r->length)}, {"log_time", Num(r->log_time)}, {"create_time", Num(r->create_time)}, {"data_size", Num(r->data_size)}, {"name", r->name}, {"media_type", r->media_type}});
  else if (auto* r = std::get_if<Statistics>(&rec)) fields = Fields({{"message_count", Num(r->message_count)}, {"schema_count", Num(r->schema_count)}, {"channel_count", Num(r->channel_count)}, {"attachment_count", Num(r->attachment_count)}, {"metadata_count", Num(r->metadata_count)}, {"chunk_count", Num(r->chunk_count)}, {"message_start_time", Num(r->message_start_time)}, {"message_end_time", Num(r->message_end_time)}, {"channel_message_counts", Map(r->channel_message_counts)}});
  else if (auto* r = std::get_if<Metadata>(&rec)) fields = Fields({{"name", r->name}, {"metadata", Map(r->metadata)}});
  else if (auto* r = std::get_if<MetadataIndex>(&rec)) fields = Fields({{"offset", Num(r->offset)}, {"length", Num(r->length)}, {"name", r->name}});
  else if (auto* r = std::get_if<SummaryOffset>(&rec)) fields = Fields({{"group_opcode", Num(static_cast<int>(r->group_opcode))}, {"group_start", Num(r->group_start)}, {"group_length", Num(r->group_length)}});
  else if (auto* r = std::get_if<DataEnd>(&rec)) fields = Fields({{"data_section_crc", Num(r->data_section_crc)}});
  else fields = json::array();
  return json{{"type", type}, {"fields", fields}};
}

// --- JSON back to records, for the writer test ---------------------------------------------------

std::map<std::string, json> FieldMap(const json& rec) {
  std::map<std::string, json> m;
  for (const auto& f : rec["fields"]) m[f[0].get<std::string>()] = f[1];
  return m;
}
uint64_t U(const json& j) { return std::stoull(j.get<std::string>()); }
std::string B(const json& j) {
  std::string s;
  for (const auto& x : j) s.push_back(static_cast<char>(std::stoi(x.get<std::string>())));
  return s;
}
StringMap SM(const json& j) {
  StringMap m;
  for (auto it = j.begin(); it != j.end(); ++it) m[it.key()] = it.value().get<std::string>();
  return m;
}

std::vector<std::string> AllFiles() {
  std::vector<std::string> files;
  if (!testing::PathExists(kSuite)) return files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(kSuite)) {
    if (e.path().extension() == ".mcap") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

json Expected(const std::string& mcap_path) {
  const std::string json_path = mcap_path.substr(0, mcap_path.size() - 5) + ".json";
  auto text = ReadFileToString(json_path);
  EXPECT_TRUE(text.ok()) << json_path;
  return json::parse(*text);
}

TEST(McapConformance, SuiteIsComplete) {
  OMNI_REQUIRE_DATA(kSuite);
  EXPECT_EQ(AllFiles().size(), 416u);
}

TEST(McapConformance, StreamedReaderMatchesExpectedRecords) {
  OMNI_REQUIRE_DATA(kSuite);
  int checked = 0;
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    auto src = FileSource::Open(path);
    ASSERT_TRUE(src.ok());
    json records = json::array();
    auto summary = ReadMcapStream(**src, McapStreamOptions{}, [&](const Record& r, const McapRecordPosition&) {
      if (!std::holds_alternative<Chunk>(r) && !std::holds_alternative<MessageIndex>(r)) records.push_back(ToJson(r));
      return Status::Ok();
    });
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    EXPECT_TRUE(summary->problems.empty()) << summary->problems.front();
    EXPECT_TRUE(summary->has_footer);
    const json expected = Expected(path)["records"];
    ASSERT_EQ(records.size(), expected.size());
    for (size_t i = 0; i < records.size(); ++i) EXPECT_EQ(records[i], expected[i]) << "record " << i;
    ++checked;
  }
  EXPECT_EQ(checked, 416);
}

// omni info without --check (summary and message indexes) describes every file of the suite as
// reading every byte does, whatever the summary lacks (channels or schemas only in the chunks,
// unindexed metadata, no message indexes, no summary at all): it falls back to the full read.
TEST(McapConformance, InfoFromTheIndexesAsFromEveryByte) {
  OMNI_REQUIRE_DATA(kSuite);
  int checked = 0, from_indexes = 0;
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    auto fast = InspectLog(path);
    auto full = InspectLog(path, InspectOptions{/*check=*/true});
    ASSERT_TRUE(fast.ok() && full.ok());
    from_indexes += !fast->checked;
    EXPECT_EQ(fast->message_count, full->message_count);
    EXPECT_EQ(fast->start_ns, full->start_ns);
    EXPECT_EQ(fast->end_ns, full->end_ns);
    EXPECT_EQ(fast->chunk_count, full->chunk_count);
    EXPECT_EQ(fast->compression, full->compression);
    EXPECT_EQ(fast->metadata, full->metadata);
    ASSERT_EQ(fast->topics.size(), full->topics.size());
    for (size_t i = 0; i < fast->topics.size(); ++i) {
      EXPECT_EQ(fast->topics[i].topic, full->topics[i].topic);
      EXPECT_EQ(fast->topics[i].schema, full->topics[i].schema);
      EXPECT_EQ(fast->topics[i].encoding, full->topics[i].encoding);
      EXPECT_EQ(fast->topics[i].count, full->topics[i].count);
      EXPECT_EQ(fast->topics[i].rate_hz, full->topics[i].rate_hz);
    }
    ++checked;
  }
  EXPECT_EQ(checked, 416);
  EXPECT_GT(from_indexes, 0);  // Some files are described from their indexes (not all fall back).
  std::printf("%d of %d files described from their summary and indexes\n", from_indexes, checked);
}

TEST(McapConformance, IndexedReaderMatchesExpected) {
  OMNI_REQUIRE_DATA(kSuite);
  int from_summary = 0;
  for (const std::string& path : AllFiles()) {
    SCOPED_TRACE(path);
    auto src = FileSource::Open(path);
    ASSERT_TRUE(src.ok());
    auto reader = McapIndexedReader::Open(src->get());
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    EXPECT_TRUE((*reader)->problems().empty()) << (*reader)->problems().front();
    from_summary += (*reader)->used_summary();
    json messages = json::array();
    ASSERT_TRUE((*reader)->ReadMessages({}, [&](const Channel&, const Message& m) {
      messages.push_back(ToJson(m));
      return Status::Ok();
    }).ok());
    json schemas = json::array(), channels = json::array(), stats = json::array();
    for (const auto& [id, s] : (*reader)->schemas()) schemas.push_back(ToJson(s));
    for (const auto& [id, c] : (*reader)->channels()) channels.push_back(ToJson(c));
    if ((*reader)->statistics()) stats.push_back(ToJson(*(*reader)->statistics()));

    // What the JSON says: schemas and channels by id, messages stably sorted by log time.
    std::map<uint64_t, json> ex_schemas, ex_channels;
    std::vector<std::pair<uint64_t, json>> ex_messages;
    json ex_stats = json::array();
    const json expected = Expected(path);
    for (const json& r : expected["records"]) {
      const std::string type = r["type"];
      auto f = FieldMap(r);
      if (type == "Schema") ex_schemas[U(f["id"])] = r;
      if (type == "Channel") ex_channels[U(f["id"])] = r;
      if (type == "Message") ex_messages.emplace_back(U(f["log_time"]), r);
      if (type == "Statistics") ex_stats.push_back(r);
    }
    std::stable_sort(ex_messages.begin(), ex_messages.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    json em = json::array(), es = json::array(), ec = json::array();
    for (auto& [t, r] : ex_messages) em.push_back(r);
    for (auto& [id, r] : ex_schemas) es.push_back(r);
    for (auto& [id, r] : ex_channels) ec.push_back(r);
    EXPECT_EQ(messages, em);
    EXPECT_EQ(schemas, es);
    EXPECT_EQ(channels, ec);
    EXPECT_EQ(stats, ex_stats);
  }
  EXPECT_GT(from_summary, 50) << "files with a full summary should be read through it";
}

TEST(McapConformance, WriterReproducesFilesByteForByte) {
  OMNI_REQUIRE_DATA(kSuite);
  int checked = 0;
  for (const std::string& path : AllFiles()) {
    const json expected = Expected(path);
    std::set<std::string> features;
    for (const auto& f : expected["meta"]["variant"]["features"]) features.insert(f.get<std::string>());
    if (features.count("pad")) continue;
    SCOPED_TRACE(path);
    McapWriterOptions o;
    o.chunked = features.count("ch") > 0;
    o.message_indexes = features.count("mx") > 0;
    o.chunk_indexes = features.count("chx") > 0;
    o.statistics = features.count("st") > 0;
    o.repeat_schemas = features.count("rsh") > 0;
    o.repeat_channels = features.count("rch") > 0;
    o.attachment_indexes = features.count("ax") > 0;
    o.metadata_indexes = features.count("mdx") > 0;
    o.summary_offsets = features.count("sum") > 0;
    o.compression = Compression::kNone;
    o.chunk_size_bytes = uint64_t{1} << 40;
    o.chunk_duration_ns = 0;
    BufferSink sink;
    std::unique_ptr<McapWriter> writer;
    for (const json& r : expected["records"]) {
      const std::string type = r["type"];
      auto f = FieldMap(r);
      if (type == "Header") {
        o.profile = f["profile"];
        o.library = f["library"];
        writer = std::make_unique<McapWriter>(&sink, o);
        ASSERT_TRUE(writer->Open().ok());
      } else if (type == "Schema") {
        ASSERT_TRUE(writer->AddSchema(Schema{static_cast<uint16_t>(U(f["id"])), f["name"], f["encoding"], B(f["data"])}).ok());
      } else if (type == "Channel") {
        ASSERT_TRUE(writer->AddChannel(Channel{static_cast<uint16_t>(U(f["id"])), static_cast<uint16_t>(U(f["schema_id"])),
                                               f["topic"], f["message_encoding"], SM(f["metadata"])}).ok());
      } else if (type == "Message") {
        ASSERT_TRUE(writer->WriteMessage(Message{static_cast<uint16_t>(U(f["channel_id"])), static_cast<uint32_t>(U(f["sequence"])),
                                                 U(f["log_time"]), U(f["publish_time"]), B(f["data"])}).ok());
      } else if (type == "Attachment") {
        Attachment a;
        a.log_time = U(f["log_time"]);
        a.create_time = U(f["create_time"]);
        a.name = f["name"];
        a.media_type = f["media_type"];
        a.data = B(f["data"]);
        ASSERT_TRUE(writer->WriteAttachment(a).ok());
      } else if (type == "Metadata") {
        ASSERT_TRUE(writer->WriteMetadata(Metadata{f["name"], SM(f["metadata"])}).ok());
      }
    }
    ASSERT_TRUE(writer->Close().ok());
    auto file = ReadFileToString(path);
    ASSERT_TRUE(file.ok());
    ASSERT_EQ(sink.buffer().size(), file->size());
    if (sink.buffer() != *file) {
      size_t i = 0;
      while (sink.buffer()[i] == (*file)[i]) ++i;
      ADD_FAILURE() << "first differing byte at " << i;
    }
    ++checked;
  }
  EXPECT_GT(checked, 100);
  std::printf("writer reproduced %d files byte for byte\n", checked);
}

}  // namespace
}  // namespace omni::formats
