// MCAP writer and readers on OmniKit-style files: round trips with each compression, chunk limits,
// indexed reads by time and topic that touch only the chunks needed, and damaged input
// (truncation at every offset, bit flips, non-MCAP files) recovered or reported, never a crash.
#include <gtest/gtest.h>

#include <random>

#include "omni/formats/mcap_reader.h"
#include "omni/formats/mcap_writer.h"

namespace omni::formats {
namespace {

using namespace mcap;

struct Written {
  std::string bytes;
  std::vector<Message> messages;  // In write order.
};

// 3 channels, `n` messages 10 ms apart with pseudo-random payloads, one attachment, one metadata.
Written WriteSample(const McapWriterOptions& options, int n = 300) {
  BufferSink sink;
  McapWriter w(&sink, options);
  EXPECT_TRUE(w.Open().ok());
  const uint16_t schema = *w.AddSchema("sensor_msgs/msg/Imu", "ros2msg", "float64 x");
  const uint16_t imu = *w.AddChannel("/imu0", "cdr", schema);
  const uint16_t cam = *w.AddChannel("/cam0/image_raw", "cdr", schema);
  const uint16_t raw = *w.AddChannel("/raw", "application/octet-stream", 0);
  std::mt19937 rng(42);
  Written out;
  for (int i = 0; i < n; ++i) {
    Message m;
    m.channel_id = i % 3 == 0 ? imu : (i % 3 == 1 ? cam : raw);
    m.sequence = static_cast<uint32_t>(i);
    m.log_time = 1'000'000'000ull + 10'000'000ull * i;
    m.publish_time = m.log_time;
    m.data.resize(1 + rng() % 200);
    for (char& c : m.data) c = static_cast<char>(rng());
    EXPECT_TRUE(w.WriteMessage(m).ok());
    out.messages.push_back(m);
  }
  Attachment a;
  a.name = "rig/camchain.yaml";
  a.media_type = "application/x-yaml";
  a.data = "cam0: {}\n";
  EXPECT_TRUE(w.WriteAttachment(a).ok());
  EXPECT_TRUE(w.WriteMetadata(Metadata{"recording", {{"operator", "test"}}}).ok());
  EXPECT_TRUE(w.Close().ok());
  out.bytes = sink.buffer();
  return out;
}

std::vector<Message> StreamMessages(const std::string& bytes, McapStreamSummary* summary = nullptr) {
  BufferSource src(bytes);
  std::vector<Message> got;
  auto s = ReadMcapStream(src, {}, [&](const Record& r, const McapRecordPosition&) {
    if (auto* m = std::get_if<Message>(&r)) got.push_back(*m);
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  if (summary && s.ok()) *summary = *s;
  return got;
}

bool SameMessage(const Message& a, const Message& b) {
  return a.channel_id == b.channel_id && a.sequence == b.sequence && a.log_time == b.log_time &&
         a.publish_time == b.publish_time && a.data == b.data;
}

class McapRoundTrip : public ::testing::TestWithParam<Compression> {};

TEST_P(McapRoundTrip, BothReadersReturnWhatWasWritten) {
  McapWriterOptions o;
  o.compression = GetParam();
  o.chunk_size_bytes = 4096;  // Many chunks.
  const Written w = WriteSample(o);
  McapStreamSummary summary;
  const std::vector<Message> streamed = StreamMessages(w.bytes, &summary);
  EXPECT_TRUE(summary.problems.empty()) << summary.problems.front();
  EXPECT_TRUE(summary.has_footer);
  EXPECT_GT(summary.chunks, 5u);
  ASSERT_EQ(streamed.size(), w.messages.size());
  for (size_t i = 0; i < streamed.size(); ++i) EXPECT_TRUE(SameMessage(streamed[i], w.messages[i])) << i;

  BufferSource src(w.bytes);
  auto reader = McapIndexedReader::Open(&src);
  ASSERT_TRUE(reader.ok());
  EXPECT_TRUE((*reader)->used_summary());
  EXPECT_TRUE((*reader)->problems().empty());
  ASSERT_TRUE((*reader)->statistics());
  EXPECT_EQ((*reader)->statistics()->message_count, w.messages.size());
  EXPECT_EQ((*reader)->statistics()->chunk_count, (*reader)->chunk_indexes().size());
  EXPECT_EQ((*reader)->header().profile, "ros2");
  std::vector<Message> indexed;
  ASSERT_TRUE((*reader)->ReadMessages({}, [&](const Channel&, const Message& m) {
    indexed.push_back(m);
    return Status::Ok();
  }).ok());
  ASSERT_EQ(indexed.size(), w.messages.size());
  for (size_t i = 0; i < indexed.size(); ++i) EXPECT_TRUE(SameMessage(indexed[i], w.messages[i])) << i;
  ASSERT_EQ((*reader)->attachment_indexes().size(), 1u);
  auto att = (*reader)->ReadAttachment((*reader)->attachment_indexes()[0]);
  ASSERT_TRUE(att.ok());
  EXPECT_EQ(att->data, "cam0: {}\n");
  auto meta = (*reader)->ReadMetadata((*reader)->metadata_indexes()[0]);
  ASSERT_TRUE(meta.ok());
  EXPECT_EQ(meta->metadata.at("operator"), "test");
}

INSTANTIATE_TEST_SUITE_P(Compressions, McapRoundTrip,
                         ::testing::Values(Compression::kNone, Compression::kLz4, Compression::kZstd),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(McapWriter, ChunkDurationBoundsDataAtRisk) {
  McapWriterOptions o;
  o.chunk_size_bytes = 1u << 30;   // Only the time limit applies.
  o.chunk_duration_ns = 500'000'000;  // 0.5 s; messages every 10 ms over 3 s.
  const Written w = WriteSample(o);
  BufferSource src(w.bytes);
  auto reader = McapIndexedReader::Open(&src);
  ASSERT_TRUE(reader.ok());
  EXPECT_GE((*reader)->chunk_indexes().size(), 6u);
  for (const ChunkIndex& ci : (*reader)->chunk_indexes()) {
    EXPECT_LE(ci.message_end_time - ci.message_start_time, 500'000'000u);
  }
}

// Counts the bytes a reader pulls from its source.
class CountingSource : public ByteSource {
 public:
  explicit CountingSource(const ByteSource* inner) : inner_(inner) {}
  uint64_t Size() const override { return inner_->Size(); }
  Status Read(uint64_t offset, uint64_t size, std::string* out) const override {
    bytes_ += size;
    return inner_->Read(offset, size, out);
  }
  std::string Name() const override { return inner_->Name(); }
  mutable uint64_t bytes_ = 0;

 private:
  const ByteSource* inner_;
};

TEST(McapIndexedReader, TimeRangeAndTopicReadOnlyTheChunksNeeded) {
  McapWriterOptions o;
  o.chunk_size_bytes = 2048;
  const Written w = WriteSample(o, 3000);
  BufferSource inner(w.bytes);
  CountingSource src(&inner);
  auto reader = McapIndexedReader::Open(&src);
  ASSERT_TRUE(reader.ok());
  const uint64_t open_bytes = src.bytes_;
  EXPECT_LT(open_bytes, w.bytes.size() / 5) << "opening reads the summary, not the data";
  McapIndexedReader::MessageFilter f;
  f.start_time = 1'000'000'000ull + 10'000'000ull * 1000;  // Messages 1000..1099 (1 s of 30 s).
  f.end_time = 1'000'000'000ull + 10'000'000ull * 1100;
  f.topics = {"/imu0"};
  std::vector<Message> got;
  ASSERT_TRUE((*reader)->ReadMessages(f, [&](const Channel& c, const Message& m) {
    EXPECT_EQ(c.topic, "/imu0");
    got.push_back(m);
    return Status::Ok();
  }).ok());
  std::vector<Message> expected;
  for (const Message& m : w.messages) {
    if (m.channel_id == 0 && m.log_time >= f.start_time && m.log_time < f.end_time) expected.push_back(m);
  }
  ASSERT_EQ(got.size(), expected.size());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_TRUE(SameMessage(got[i], expected[i]));
  EXPECT_LT(src.bytes_ - open_bytes, w.bytes.size() / 10) << "a 1/30 time window reads a small share of the file";
}

TEST(McapIndexedReader, OutOfOrderLogTimesComeBackSorted) {
  BufferSink sink;
  McapWriterOptions o;
  o.chunk_size_bytes = 64;  // One or two messages per chunk, overlapping time ranges.
  o.chunk_duration_ns = 0;
  McapWriter w(&sink, o);
  ASSERT_TRUE(w.Open().ok());
  const uint16_t ch = *w.AddChannel("/t", "raw", 0);
  const std::vector<uint64_t> times = {50, 10, 40, 20, 30, 30, 5, 60};
  for (size_t i = 0; i < times.size(); ++i) {
    ASSERT_TRUE(w.WriteMessage(Message{ch, static_cast<uint32_t>(i), times[i], times[i], "x"}).ok());
  }
  ASSERT_TRUE(w.Close().ok());
  BufferSource src(sink.buffer());
  auto reader = McapIndexedReader::Open(&src);
  ASSERT_TRUE(reader.ok());
  std::vector<uint64_t> got;
  std::vector<uint32_t> seq;
  ASSERT_TRUE((*reader)->ReadMessages({}, [&](const Channel&, const Message& m) {
    got.push_back(m.log_time);
    seq.push_back(m.sequence);
    return Status::Ok();
  }).ok());
  EXPECT_EQ(got, (std::vector<uint64_t>{5, 10, 20, 30, 30, 40, 50, 60}));
  EXPECT_EQ(seq[3], 4u);  // Ties keep file order.
  EXPECT_EQ(seq[4], 5u);
}

TEST(McapStreamReader, TruncatedAnywhereRecoversEveryCompleteChunk) {
  McapWriterOptions o;
  o.chunk_size_bytes = 1024;
  o.compression = Compression::kLz4;
  const Written w = WriteSample(o, 120);
  // Where each chunk ends, and how many messages precede that point.
  std::vector<std::pair<uint64_t, size_t>> chunk_ends;
  {
    BufferSource src(w.bytes);
    size_t count = 0;
    uint64_t last_chunk = 0;
    bool in_chunk = false;
    auto s = ReadMcapStream(src, {}, [&](const Record& r, const McapRecordPosition& p) {
      if (std::holds_alternative<Chunk>(r)) {
        if (in_chunk) chunk_ends.emplace_back(last_chunk, count);
        in_chunk = true;
        last_chunk = p.offset + p.length;
      }
      if (std::holds_alternative<Message>(r)) ++count;
      return Status::Ok();
    });
    ASSERT_TRUE(s.ok());
    chunk_ends.emplace_back(last_chunk, count);
  }
  ASSERT_GT(chunk_ends.size(), 10u);
  for (uint64_t cut = 0; cut < w.bytes.size(); cut += (cut < 200 ? 1 : 13)) {
    const std::string part = w.bytes.substr(0, cut);
    BufferSource src(part);
    size_t got = 0;
    auto s = ReadMcapStream(src, {}, [&](const Record& r, const McapRecordPosition&) {
      got += std::holds_alternative<Message>(r);
      return Status::Ok();
    });
    if (cut < kMagicSize) {
      EXPECT_FALSE(s.ok()) << cut;  // Not even the magic: "not an MCAP file".
      continue;
    }
    ASSERT_TRUE(s.ok()) << "cut at " << cut << ": " << s.status().ToString();
    size_t expected = 0;
    for (const auto& [end, count] : chunk_ends) {
      if (end <= cut) expected = count;
    }
    EXPECT_EQ(got, expected) << "cut at " << cut;
    EXPECT_FALSE(s->problems.empty()) << "a cut file must be reported, cut at " << cut;
    EXPECT_FALSE(s->has_footer);
    EXPECT_LE(s->end_of_valid_data, cut);
  }
}

TEST(McapReaders, BitFlipsAreReportedNotFatal) {
  McapWriterOptions o;
  o.chunk_size_bytes = 2048;
  o.compression = Compression::kZstd;
  const Written w = WriteSample(o, 200);
  std::mt19937 rng(1);
  int reported = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string bytes = w.bytes;
    const size_t pos = kMagicSize + rng() % (bytes.size() - kMagicSize);
    bytes[pos] = static_cast<char>(bytes[pos] ^ (1 << (rng() % 8)));
    BufferSource src(bytes);
    size_t messages = 0;
    auto s = ReadMcapStream(src, {}, [&](const Record& r, const McapRecordPosition&) {
      messages += std::holds_alternative<Message>(r);
      return Status::Ok();
    });
    ASSERT_TRUE(s.ok()) << "flip at " << pos;
    EXPECT_LE(messages, w.messages.size() + 1);
    reported += !s->problems.empty();
    // The indexed reader opens or fails cleanly, and reading either works or reports an error.
    auto reader = McapIndexedReader::Open(&src);
    if (reader.ok()) {
      (void)(*reader)->ReadMessages({}, [](const Channel&, const Message&) { return Status::Ok(); });
    }
  }
  // Every byte of an OmniKit file is covered by a CRC or is structure, so nearly every flip shows.
  EXPECT_GT(reported, 270);
}

TEST(McapReaders, NonMcapInputGetsAClearError) {
  for (const std::string& bytes : {std::string(), std::string("hello world, not mcap"), std::string(7, '\x89')}) {
    BufferSource src(bytes, "input.bin");
    auto s = ReadMcapStream(src, {}, [](const Record&, const McapRecordPosition&) { return Status::Ok(); });
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.status().message().find("input.bin"), std::string::npos) << s.status().message();
    auto r = McapIndexedReader::Open(&src);
    EXPECT_FALSE(r.ok());
  }
}

TEST(McapStreamReader, UnknownOpcodesAreSkipped) {
  McapWriterOptions o;
  o.chunked = false;
  Written w = WriteSample(o, 3);
  // Insert a record with opcode 0x80 (reserved for user records) right after the header.
  std::string unknown;
  EncodeRecord(UnknownRecord{0x80, "future"}, &unknown);
  const size_t header_end = kMagicSize + kRecordPrefixSize + 8 + 4 + 7;  // profile "ros2", library "omnikit".
  std::string bytes = w.bytes.substr(0, header_end) + unknown + w.bytes.substr(header_end);
  BufferSource src(bytes);
  int unknowns = 0, messages = 0;
  auto s = ReadMcapStream(src, McapStreamOptions{false}, [&](const Record& r, const McapRecordPosition&) {
    unknowns += std::holds_alternative<UnknownRecord>(r);
    messages += std::holds_alternative<Message>(r);
    return Status::Ok();
  });
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(unknowns, 1);
  EXPECT_EQ(messages, 3);
}

TEST(McapWriter, RejectsMisuse) {
  BufferSink sink;
  McapWriter w(&sink, McapWriterOptions{});
  EXPECT_FALSE(w.WriteMessage(Message{}).ok());  // Not open.
  ASSERT_TRUE(w.Open().ok());
  EXPECT_FALSE(w.WriteMessage(Message{}).ok());  // Unknown channel.
  EXPECT_FALSE(w.AddChannel("/a", "cdr", 7).ok());  // Unknown schema.
  EXPECT_FALSE(w.AddSchema(Schema{0, "x", "y", ""}).ok());
  ASSERT_TRUE(w.AddSchema(Schema{3, "x", "y", "a"}).ok());
  EXPECT_TRUE(w.AddSchema(Schema{3, "x", "y", "a"}).ok());   // Identical: fine.
  EXPECT_FALSE(w.AddSchema(Schema{3, "x", "y", "b"}).ok());  // Conflicting.
  McapWriterOptions bad;
  bad.compression_level = 40;
  EXPECT_FALSE(bad.Validate().ok());
}

}  // namespace
}  // namespace omni::formats
