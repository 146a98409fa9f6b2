// omni info / omni recover as library calls: counts, rates, integrity and gaps of a known log;
// recovery of a cut-off log keeps every complete chunk and names the lost time range.
#include "omni/formats/log_tools.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/formats/log.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::formats {
namespace {

// 4 s at 20 Hz (4 cameras of 16x8) and 500 Hz IMU, one dropped camera frame, one 20 ms IMU gap,
// 1 s chunks; with `mismatch`, also a camera-1 image 1 ms after the set at 3 s.
std::string WriteKnownLog(const std::string& dir, Compression compression = Compression::kZstd, bool mismatch = false) {
  const Rig rig = testing::ReferenceRig();
  const std::string path = dir + "/known.mcap";
  LogWriterOptions o;
  o.mcap.compression = compression;
  o.mcap.chunk_duration_ns = 1'000'000'000;
  auto w = LogWriter::Create(path, rig, o);
  EXPECT_TRUE(w.ok());
  const int64_t t0 = 5'000'000'000;
  for (int64_t i = 0; i < 2000; ++i) {
    const int64_t t = t0 + i * 2'000'000;
    if (i > 1000 && i < 1010) continue;  // 9 samples missing: one 20 ms gap.
    if (i % 25 == 0) {
      FrameSet f;
      f.t_ns = t;
      for (int c = 0; c < 4; ++c) f.images.push_back(CameraImage{16, 8, "mono8", 16, std::vector<uint8_t>(128, static_cast<uint8_t>(c))});
      if (i == 500) f.images[3].reset();
      EXPECT_TRUE((*w)->WriteFrameSet(f).ok());
      if (mismatch && i == 1500) {
        f.t_ns += 1'000'000;
        for (int c = 0; c < 4; ++c)
          if (c != 1) f.images[c].reset();
        EXPECT_TRUE((*w)->WriteFrameSet(f).ok());
      }
    }
    ImuSample s;
    s.t_ns = t;
    s.accel = {0, 0, 9.81};
    EXPECT_TRUE((*w)->WriteImu(s).ok());
  }
  EXPECT_TRUE((*w)->Close().ok());
  return path;
}

TEST(InspectLog, ReportsCountsRatesIntegrityAndGaps) {
  const std::string dir = testing::MakeTempDir();
  const std::string path = WriteKnownLog(dir);
  auto info = InspectLog(path, InspectOptions{/*check=*/true});
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_TRUE(info->checked);
  EXPECT_TRUE(info->problems.empty()) << info->problems.front();
  EXPECT_TRUE(info->crc_ok);
  EXPECT_TRUE(info->has_summary);
  EXPECT_TRUE(info->has_rig);
  EXPECT_EQ(info->compression, "zstd");
  EXPECT_GE(info->chunk_count, 4u);
  EXPECT_EQ(info->frame_sets_complete, 79u);
  EXPECT_EQ(info->frame_sets_incomplete, 1u);
  EXPECT_EQ(info->frame_sets_mismatched, 0u);
  EXPECT_EQ(info->imu_samples, 1991u);
  EXPECT_EQ(info->imu_gaps, 1u);
  EXPECT_EQ(info->imu_max_gap_ns, 20'000'000);
  ASSERT_EQ(info->topics.size(), 6u);  // 4 cameras, the IMU and the rig's /tf_static.
  for (const auto& t : info->topics) {
    if (t.topic == "/tf_static") {
      EXPECT_EQ(t.schema, "tf2_msgs/msg/TFMessage");
      EXPECT_EQ(t.count, 1u);
    } else if (t.topic == "/imu0") {
      EXPECT_EQ(t.schema, "sensor_msgs/msg/Imu");
      EXPECT_EQ(t.count, 1991u);
      EXPECT_NEAR(t.rate_hz, 1990 / 3.998, 1e-6);
    } else if (t.topic == "/cam3/image_raw") {
      EXPECT_EQ(t.count, 79u);
    } else {
      EXPECT_EQ(t.count, 80u) << t.topic;
      EXPECT_NEAR(t.rate_hz, 20.0, 1e-9);
    }
  }
  const auto j = nlohmann::json::parse(info->ToJson());
  for (const char* key : {"message_count", "start_ns", "end_ns", "chunk_count", "compression", "topics", "frame_sets", "imu_gaps", "problems"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["frame_sets"]["incomplete"], 1);
  EXPECT_EQ(j["topics"][0]["topic"], "/cam0/image_raw");
}

// Without --check, the summary and the message indexes give the same description as reading every
// byte (CRCs aside): counts, rates, time span, chunks, frame sets (a missing camera, a mismatched
// stamp), IMU gaps, metadata.
TEST(InspectLog, FromTheIndexesAsFromEveryByte) {
  const std::string dir = testing::MakeTempDir();
  for (const Compression compression : {Compression::kZstd, Compression::kNone}) {
    const std::string path = WriteKnownLog(dir, compression, /*mismatch=*/true);
    auto full = InspectLog(path, InspectOptions{/*check=*/true});
    auto fast = InspectLog(path);
    ASSERT_TRUE(full.ok() && fast.ok());
    EXPECT_TRUE(full->checked);
    EXPECT_FALSE(fast->checked);
    EXPECT_EQ(full->frame_sets_complete, 78u);
    EXPECT_EQ(full->frame_sets_incomplete, 1u);
    EXPECT_EQ(full->frame_sets_mismatched, 2u);  // The set at 3 s and the lone image after it.
    EXPECT_EQ(fast->frame_sets_complete, full->frame_sets_complete);
    EXPECT_EQ(fast->frame_sets_incomplete, full->frame_sets_incomplete);
    EXPECT_EQ(fast->frame_sets_mismatched, full->frame_sets_mismatched);
    EXPECT_EQ(fast->message_count, full->message_count);
    EXPECT_EQ(fast->start_ns, full->start_ns);
    EXPECT_EQ(fast->end_ns, full->end_ns);
    EXPECT_EQ(fast->chunk_count, full->chunk_count);
    EXPECT_EQ(fast->compression, full->compression);
    EXPECT_EQ(fast->imu_samples, full->imu_samples);
    EXPECT_EQ(fast->imu_gaps, full->imu_gaps);
    EXPECT_EQ(fast->imu_max_gap_ns, full->imu_max_gap_ns);
    EXPECT_EQ(fast->has_rig, full->has_rig);
    EXPECT_EQ(fast->metadata, full->metadata);
    EXPECT_EQ(fast->problems, full->problems);
    ASSERT_EQ(fast->topics.size(), full->topics.size());
    for (size_t i = 0; i < fast->topics.size(); ++i) {
      EXPECT_EQ(fast->topics[i].topic, full->topics[i].topic);
      EXPECT_EQ(fast->topics[i].schema, full->topics[i].schema);
      EXPECT_EQ(fast->topics[i].count, full->topics[i].count);
      EXPECT_EQ(fast->topics[i].first_ns, full->topics[i].first_ns);
      EXPECT_EQ(fast->topics[i].last_ns, full->topics[i].last_ns);
    }
    // The JSON says the CRCs were not checked rather than that they are fine.
    const auto j = nlohmann::json::parse(fast->ToJson());
    EXPECT_TRUE(j["crc_ok"].is_null());
    EXPECT_EQ(j["checked"], false);
    EXPECT_NE(fast->ToText().find("not checked"), std::string::npos);
  }
}

TEST(InspectLog, ReportsCrcDamage) {
  const std::string dir = testing::MakeTempDir();
  const std::string path = WriteKnownLog(dir, Compression::kNone);
  auto bytes = ReadFileToString(path);
  ASSERT_TRUE(bytes.ok());
  std::string damaged = *bytes;
  damaged[damaged.size() / 2] ^= 0x10;  // Inside an uncompressed chunk.
  ASSERT_TRUE(WriteFileAtomically(dir + "/damaged.mcap", damaged).ok());
  auto info = InspectLog(dir + "/damaged.mcap", InspectOptions{/*check=*/true});
  ASSERT_TRUE(info.ok());
  EXPECT_FALSE(info->crc_ok);
  EXPECT_FALSE(info->problems.empty());
}

TEST(RecoverLog, CutOffLogKeepsEveryCompleteChunk) {
  const std::string dir = testing::MakeTempDir();
  const std::string path = WriteKnownLog(dir);
  auto bytes = ReadFileToString(path);
  ASSERT_TRUE(bytes.ok());
  // Cut in the middle of the third chunk.
  BufferSource full(*bytes);
  std::vector<std::pair<uint64_t, uint64_t>> chunks;  // (offset, messages before it)
  uint64_t count = 0;
  ASSERT_TRUE(ReadMcapStream(full, {}, [&](const mcap::Record& r, const McapRecordPosition& p) {
                if (std::holds_alternative<mcap::Chunk>(r)) chunks.emplace_back(p.offset, count);
                if (std::holds_alternative<mcap::Message>(r)) ++count;
                return Status::Ok();
              }).ok());
  ASSERT_GE(chunks.size(), 4u);
  const uint64_t cut = chunks[2].first + 100;
  ASSERT_TRUE(WriteFileAtomically(dir + "/cut.mcap", bytes->substr(0, cut)).ok());
  auto rec = RecoverLog(dir + "/cut.mcap", dir + "/fixed.mcap");
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  EXPECT_EQ(rec->messages_saved, chunks[2].second);
  EXPECT_EQ(rec->attachments_saved, 2u);  // The rig travels on.
  EXPECT_TRUE(rec->anything_lost());
  ASSERT_EQ(rec->lost.size(), 1u);
  EXPECT_TRUE(rec->lost[0].has_time_range);
  EXPECT_GT(rec->lost[0].end_time, rec->lost[0].start_time);
  EXPECT_NE(rec->ToText().find("lost:"), std::string::npos);
  // The output is a complete, indexed, clean log.
  auto info = InspectLog(dir + "/fixed.mcap");
  ASSERT_TRUE(info.ok());
  EXPECT_TRUE(info->problems.empty()) << info->problems.front();
  EXPECT_TRUE(info->has_summary);
  EXPECT_TRUE(info->has_rig);
  EXPECT_EQ(info->message_count, chunks[2].second);

  // An undamaged log recovers with nothing lost.
  auto clean = RecoverLog(path, dir + "/same.mcap");
  ASSERT_TRUE(clean.ok());
  EXPECT_FALSE(clean->anything_lost()) << clean->ToText();
  EXPECT_EQ(clean->messages_saved, count);
}

TEST(RecoverLog, NonMcapInputFailsWithoutOutput) {
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/junk.bin", "this is not an mcap file").ok());
  auto rec = RecoverLog(dir + "/junk.bin", dir + "/out.mcap");
  ASSERT_FALSE(rec.ok());
  EXPECT_NE(rec.status().message().find("junk.bin"), std::string::npos);
  EXPECT_FALSE(testing::PathExists(dir + "/out.mcap"));
  EXPECT_FALSE(testing::PathExists(dir + "/out.mcap.partial"));
}

}  // namespace
}  // namespace omni::formats
