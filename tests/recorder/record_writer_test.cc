// The recorder's writer: everything pushed is written or counted as dropped (a small queue
// budget forces drops), files split by duration, the watchdog refuses a disk below the limit,
// and the files read back with the counts the writer reports.
#include <gtest/gtest.h>

#include <sys/statvfs.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "omni/formats/log.h"
#include "omni/formats/log_tools.h"
#include "omni/recorder/record_writer.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::recorder {
namespace {

formats::FrameSet MakeSet(const Rig& rig, int64_t t_ns) {
  formats::FrameSet s;
  s.t_ns = t_ns;
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    formats::CameraImage im;
    im.width = 64, im.height = 48, im.step = 64, im.encoding = "mono8";
    im.data.assign(64 * 48, static_cast<uint8_t>(t_ns / 1000000 + c));
    s.images.push_back(im);
  }
  return s;
}

struct Counts {
  int sets = 0, imu = 0;
};

// A writer into a fresh folder with the watchdog off (test disks are small).
RecordWriterOptions TestOptions(const std::string& name) {
  RecordWriterOptions o;
  o.path = testing::MakeTempDir() + "/" + name;
  o.min_free_bytes = 0;
  return o;
}
Counts ReadBack(const std::string& path) {
  Counts c;
  auto r = formats::LogReader::Open(path);
  EXPECT_TRUE(r.ok()) << path << ": " << r.status().ToString();
  if (!r.ok()) return c;
  formats::LogReader::Callbacks cb;
  cb.on_frame_set = [&](const formats::FrameSet& s) {
    EXPECT_EQ(s.integrity, formats::FrameSet::Integrity::kComplete);
    ++c.sets;
    return Status::Ok();
  };
  cb.on_imu = [&](const formats::ImuSample&) {
    ++c.imu;
    return Status::Ok();
  };
  EXPECT_TRUE((*r)->Read(cb).ok());
  return c;
}

TEST(RecordWriter, WritesOrCountsEverythingAndSplits) {
  Rig rig = testing::ReferenceRig();
  RecordWriterOptions o = TestOptions("flight.mcap");
  const std::string dir = std::filesystem::path(o.path).parent_path().string();
  o.split_s = 2.0;
  o.log.mcap.compression = formats::Compression::kLz4;
  auto w = RecordWriter::Start(rig, o);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  // 5 s: 100 frame sets, 2500 IMU samples, pushed in time order.
  int pushed_sets = 0, pushed_imu = 0;
  for (int k = 0; k < 2500; ++k) {
    const int64_t t = 1'000'000'000 + k * 2'000'000LL;
    if ((*w)->Push(formats::ImuSample{t, {0, 0, 0.1}, {0, 0, 9.81}})) ++pushed_imu;
    if (k % 25 == 0 && (*w)->Push(MakeSet(rig, t))) ++pushed_sets;
  }
  auto st = (*w)->Stop({{"note", "test"}});
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->sets_written + st->sets_dropped, 100u);
  EXPECT_EQ(static_cast<int>(st->sets_written), pushed_sets);
  EXPECT_EQ(pushed_imu, 2500);
  EXPECT_EQ(st->imu_written, 2500u);
  EXPECT_EQ(st->files, 3);  // 5 s in files of 2 s.
  int sets = 0, imu = 0;
  for (const auto& p : st->paths) {
    const Counts c = ReadBack(p);
    sets += c.sets, imu += c.imu;
  }
  EXPECT_EQ(sets, static_cast<int>(st->sets_written));
  EXPECT_EQ(imu, 2500);
  EXPECT_EQ(st->paths[1], dir + "/flight_001.mcap");
}

TEST(RecordWriter, DropsWhenTheQueueIsFullAndCountsThem) {
  Rig rig = testing::ReferenceRig();
  RecordWriterOptions o = TestOptions("f.mcap");
  o.max_queued_bytes = 3 * 4 * 64 * 48;  // Three frame sets.
  auto w = RecordWriter::Start(rig, o);
  ASSERT_TRUE(w.ok());
  int accepted = 0;
  for (int k = 0; k < 500; ++k) accepted += (*w)->Push(MakeSet(rig, 1'000'000'000 + k * 50'000'000LL));
  auto st = (*w)->Stop();
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->sets_written + st->sets_dropped, 500u);
  EXPECT_EQ(static_cast<int>(st->sets_written), accepted);
  EXPECT_LE(st->queue_peak_bytes, o.max_queued_bytes);
  EXPECT_EQ(ReadBack(o.path).sets, accepted);
  std::printf("500 pushed at once into a 3-set queue: %d written, %llu dropped\n", accepted, static_cast<unsigned long long>(st->sets_dropped));
}

TEST(RecordWriter, WatchdogRefusesAFullDisk) {
  Rig rig = testing::ReferenceRig();
  RecordWriterOptions o;
  o.path = testing::MakeTempDir() + "/f.mcap";
  o.min_free_bytes = ~0ull;  // More than any disk has.
  auto w = RecordWriter::Start(rig, o);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.status().message().find("below the"), std::string::npos) << w.status().message();
  EXPECT_FALSE(std::filesystem::exists(o.path));
}

// The watchdog during a recording: the limit set 32 MB under the free space at the start, then
// 160 MB of frame sets. The writer stops on a check (every 64 MB), closes a valid file holding
// what it wrote, and counts the rest as dropped.
TEST(RecordWriter, WatchdogStopsARecordingCleanly) {
  Rig rig = testing::ReferenceRig();
  RecordWriterOptions o = TestOptions("f.mcap");
  struct statvfs vfs {};
  ASSERT_EQ(statvfs(std::filesystem::path(o.path).parent_path().c_str(), &vfs), 0);
  o.min_free_bytes = static_cast<uint64_t>(vfs.f_bavail) * vfs.f_frsize - (32u << 20);
  o.log.mcap.compression = formats::Compression::kNone;  // The bytes reach the disk as they are.
  auto w = RecordWriter::Start(rig, o);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  formats::FrameSet big = MakeSet(rig, 0);
  for (auto& im : big.images) im->width = 1024, im->height = 1024, im->step = 1024, im->data.assign(1024 * 1024, 7);
  int pushed = 0;
  for (int k = 0; k < 40; ++k) {  // 40 x 4 MB.
    formats::FrameSet s = big;
    s.t_ns = 1'000'000'000 + k * 50'000'000LL;
    pushed += (*w)->Push(std::move(s));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  auto st = (*w)->Stop();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.status().message().find("recording stopped"), std::string::npos) << st.status().message();
  const RecordWriterStats stats = (*w)->stats();
  EXPECT_GT(stats.sets_written, 0u);
  EXPECT_LT(stats.sets_written, 40u);
  EXPECT_EQ(stats.sets_written + stats.sets_dropped, 40u);
  EXPECT_EQ(ReadBack(o.path).sets, static_cast<int>(stats.sets_written));  // Closed and valid.
  std::printf("watchdog: %llu of %d sets written before it stopped the recording\n", static_cast<unsigned long long>(stats.sets_written), pushed);
}

// A stream that stalls: what was pushed reaches the file within the flush interval of wall time,
// though the log time stands still (so a crash then loses nothing of it).
TEST(RecordWriter, AStalledStreamIsOnDiskWithinTheFlushInterval) {
  Rig rig = testing::ReferenceRig();
  RecordWriterOptions o = TestOptions("f.mcap");
  o.flush_interval_s = 0.2;
  auto w = RecordWriter::Start(rig, o);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  for (int i = 0; i < 10; ++i) {
    formats::ImuSample s;
    s.t_ns = 1'000'000'000 + i * 2'000'000LL;
    ASSERT_TRUE((*w)->Push(s, s.t_ns));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  // The file as a crash would leave it, recovered.
  const std::string copy = o.path + ".crashed";
  std::filesystem::copy_file(o.path + ".partial", copy);
  auto rec = formats::RecoverLog(copy, o.path + ".recovered.mcap");
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  EXPECT_EQ(rec->messages_saved, 21u);  // 10 samples on /imu0, 10 time references and the rig's /tf_static.
  ASSERT_TRUE((*w)->Stop().ok());
}

}  // namespace
}  // namespace omni::recorder
