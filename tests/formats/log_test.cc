// LogWriter / LogReader: frame sets, IMU and poses come back in time order with integrity flags;
// the rig travels as an attachment; an interrupted write never leaves a file that looks complete.
#include "omni/formats/log.h"

#include <gtest/gtest.h>

#include "omni/core/file_util.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::formats {
namespace {

using testing::ReferenceRig;

CameraImage TestImage(int cam, int64_t t) {
  CameraImage img;
  img.width = 8;
  img.height = 4;
  img.step = 8;
  img.data.resize(32);
  for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<uint8_t>(cam * 50 + i + t / 1000000);
  return img;
}

TEST(Log, RoundTripInTimeOrderWithIntegrityFlags) {
  const std::string dir = testing::MakeTempDir();
  const std::string path = dir + "/flight.mcap";
  const Rig rig = ReferenceRig();
  auto writer = LogWriter::Create(path, rig);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  const int64_t t0 = 1'000'000'000;
  const int64_t frame = 50'000'000;  // 20 Hz.
  std::vector<int64_t> imu_times;
  for (int k = 0; k < 10; ++k) {
    const int64_t t = t0 + k * frame;
    // IMU at 500 Hz between frames (2 ms), written before the frame set of the same instant.
    for (int i = 0; i < 25; ++i) {
      ImuSample s;
      s.t_ns = t + i * 2'000'000;
      s.gyro = {0.01 * k, 0, 0};
      s.accel = {0, 0, 9.81};
      imu_times.push_back(s.t_ns);
      ASSERT_TRUE((*writer)->WriteImu(s).ok());
    }
    FrameSet set;
    set.t_ns = t;
    for (int c = 0; c < 4; ++c) set.images.push_back(TestImage(c, t));
    if (k == 3) set.images[2].reset();  // A dropped frame.
    if (k == 6) {
      // Camera 1 stamped 1 ms late: a mismatch, which must not be merged.
      FrameSet late;
      late.t_ns = t + 1'000'000;
      late.images.resize(4);
      late.images[1] = TestImage(1, t);
      set.images[1].reset();
      ASSERT_TRUE((*writer)->WriteFrameSet(set).ok());
      ASSERT_TRUE((*writer)->WriteFrameSet(late).ok());
    } else {
      ASSERT_TRUE((*writer)->WriteFrameSet(set).ok());
    }
    ASSERT_TRUE((*writer)->WritePose(kMocapTopic, t + 5'000'000, SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(k, 0, 1))).ok());
  }
  EXPECT_FALSE(testing::PathExists(path)) << "the log appears only when closed";
  ASSERT_TRUE((*writer)->Close().ok());
  ASSERT_TRUE(testing::PathExists(path));

  auto reader = LogReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  ASSERT_TRUE((*reader)->rig().ok()) << (*reader)->rig().status().ToString();
  EXPECT_EQ((*reader)->rig()->num_cameras(), 4);
  ASSERT_TRUE((*reader)->rig()->imu);
  EXPECT_EQ((*reader)->rig()->imu->update_rate_hz, 500.0);
  EXPECT_EQ((*reader)->rig()->cameras[2].model->params(), rig.cameras[2].model->params());

  int64_t last_t = 0;
  std::vector<int64_t> got_imu;
  std::vector<std::pair<int64_t, FrameSet::Integrity>> sets;
  int poses = 0;
  LogReader::Callbacks cb;
  cb.on_imu = [&](const ImuSample& s) {
    EXPECT_GE(s.t_ns, last_t);
    last_t = s.t_ns;
    got_imu.push_back(s.t_ns);
    return Status::Ok();
  };
  cb.on_frame_set = [&](const FrameSet& f) {
    EXPECT_GE(f.t_ns, last_t) << "a frame set comes after every sample up to its stamp";
    last_t = f.t_ns;
    sets.emplace_back(f.t_ns, f.integrity);
    if (f.integrity == FrameSet::Integrity::kComplete) {
      for (int c = 0; c < 4; ++c) EXPECT_EQ(f.images[c]->data, TestImage(c, f.t_ns).data);
    }
    return Status::Ok();
  };
  cb.on_pose = [&](const std::string& topic, const StampedPose& p) {
    EXPECT_EQ(topic, kMocapTopic);
    EXPECT_GE(p.t_ns, last_t);
    last_t = p.t_ns;
    ++poses;
    return Status::Ok();
  };
  ASSERT_TRUE((*reader)->Read(cb).ok());
  EXPECT_EQ(got_imu, imu_times);
  EXPECT_EQ(poses, 10);
  ASSERT_EQ(sets.size(), 11u);
  int complete = 0, incomplete = 0, mismatched = 0;
  for (const auto& [t, integrity] : sets) {
    complete += integrity == FrameSet::Integrity::kComplete;
    incomplete += integrity == FrameSet::Integrity::kIncomplete;
    mismatched += integrity == FrameSet::Integrity::kMismatched;
  }
  EXPECT_EQ(complete, 8);
  EXPECT_EQ(incomplete, 1);  // k = 3.
  EXPECT_EQ(mismatched, 2);  // k = 6 and its late camera.
}

TEST(Log, WriterRejectsBadFrameSets) {
  const std::string dir = testing::MakeTempDir();
  auto writer = LogWriter::Create(dir + "/x.mcap", ReferenceRig());
  ASSERT_TRUE(writer.ok());
  FrameSet wrong;
  wrong.images.resize(3);
  EXPECT_FALSE((*writer)->WriteFrameSet(wrong).ok());
  FrameSet bad_size;
  bad_size.images.resize(4);
  bad_size.images[0] = CameraImage{8, 4, "mono8", 8, std::vector<uint8_t>(10)};
  EXPECT_FALSE((*writer)->WriteFrameSet(bad_size).ok());
}

TEST(Log, NonOmniKitFilesHaveNoRig) {
  const std::string conf = testing::SharedData("mcap_conformance/data/OneMessage/OneMessage-ch-chx-mx-rch-rsh-st-sum.mcap");
  OMNI_REQUIRE_DATA(conf);
  auto reader = LogReader::Open(conf);
  ASSERT_TRUE(reader.ok());
  EXPECT_FALSE((*reader)->rig().ok());
  EXPECT_NE((*reader)->rig().status().message().find("rig/camchain.yaml"), std::string::npos);
  EXPECT_TRUE((*reader)->Read({}).ok());
}

// Damage is what the reader found wrong, not a missing summary: a complete log written without
// chunk indexes (read by a scan) is whole; the same log cut short is damaged, and CheckLogIntact
// refuses it naming omni recover, or lets it through with allow_damaged.
TEST(Log, DamageIsWhatTheReaderFoundNotAMissingIndex) {
  const std::string dir = testing::MakeTempDir();
  LogWriterOptions o;
  o.mcap.chunk_indexes = false;
  o.mcap.chunk_size_bytes = 4096;  // Several chunks, so that a cut leaves some whole.
  {
    auto w = LogWriter::Create(dir + "/noindex.mcap", ReferenceRig(), o);
    ASSERT_TRUE(w.ok());
    for (int i = 0; i < 2000; ++i) {
      ImuSample s;
      s.t_ns = 1'000'000'000 + i * 2'000'000LL;
      ASSERT_TRUE((*w)->WriteImu(s).ok());
    }
    ASSERT_TRUE((*w)->Close().ok());
  }
  auto whole = LogReader::Open(dir + "/noindex.mcap");
  ASSERT_TRUE(whole.ok());
  EXPECT_FALSE((*whole)->mcap().used_summary());  // Indexed by a scan: the case in question.
  EXPECT_EQ((*whole)->Damage(), "");
  EXPECT_TRUE(CheckLogIntact(**whole, dir + "/noindex.mcap", false).ok());
  const auto [first, last] = (*whole)->MessageSpan();
  EXPECT_EQ(first, 1'000'000'000);
  EXPECT_EQ(last, 1'000'000'000 + 1999 * 2'000'000LL);

  std::string bytes = *ReadFileToString(dir + "/noindex.mcap");
  ASSERT_TRUE(WriteFileAtomically(dir + "/cut.mcap", bytes.substr(0, bytes.size() / 2)).ok());
  auto cut = LogReader::Open(dir + "/cut.mcap");
  ASSERT_TRUE(cut.ok());
  EXPECT_NE((*cut)->Damage().find("no footer"), std::string::npos) << (*cut)->Damage();
  const Status refused = CheckLogIntact(**cut, dir + "/cut.mcap", false);
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.message().find("omni recover " + dir + "/cut.mcap --out"), std::string::npos) << refused.message();
  EXPECT_TRUE(CheckLogIntact(**cut, dir + "/cut.mcap", true).ok());
  EXPECT_LT((*cut)->MessageSpan().second, last);
}

}  // namespace
}  // namespace omni::formats
