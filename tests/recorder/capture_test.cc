// The capture sources' logic without devices: V4L2 payload conversion (GREY with row padding,
// YUYV luma, MJPEG), the mid-exposure correction from the buffer flags, the trigger grid on the
// host clock, the MCU's trigger packets through the serial link, and the replay fault syntax.
// (The V4L2 and GPIO ioctls themselves need devices: see `omni devices`; nothing here fakes them.)
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <opencv2/imgcodecs.hpp>

#include "omni/recorder/imu_link.h"
#include "omni/recorder/replay_rig.h"
#include "omni/recorder/sources.h"
#include "omni/recorder/v4l2_camera.h"

namespace omni::recorder {
namespace {

TEST(V4L2Convert, GreyRowsArePackedPastTheirPadding) {
  const int w = 5, h = 3, stride = 8;
  std::vector<uint8_t> raw(stride * h, 0xEE);  // Padding bytes hold 0xEE.
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) raw[y * stride + x] = static_cast<uint8_t>(10 * y + x);
  }
  auto im = ToMono8(V4L2_PIX_FMT_GREY, w, h, stride, raw.data(), raw.size());
  ASSERT_TRUE(im.ok()) << im.status().ToString();
  EXPECT_EQ(im->step, 5u);
  EXPECT_EQ(im->encoding, "mono8");
  ASSERT_EQ(im->data.size(), 15u);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) EXPECT_EQ(im->data[y * w + x], 10 * y + x);
  }
  // The last row needs only its pixels, not its padding.
  EXPECT_TRUE(ToMono8(V4L2_PIX_FMT_GREY, w, h, stride, raw.data(), stride * 2 + w).ok());
  auto short_frame = ToMono8(V4L2_PIX_FMT_GREY, w, h, stride, raw.data(), stride * 2 + w - 1);
  ASSERT_FALSE(short_frame.ok());
  EXPECT_NE(short_frame.status().message().find("needs 21"), std::string::npos) << short_frame.status().message();
  EXPECT_FALSE(ToMono8(V4L2_PIX_FMT_GREY, w, h, 4, raw.data(), raw.size()).ok());  // bytesperline < width.
}

TEST(V4L2Convert, YuyvKeepsTheLuma) {
  const int w = 4, h = 2;
  std::vector<uint8_t> raw(w * h * 2);  // Y0 U Y1 V per pixel pair.
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; x += 2) {
      uint8_t* p = &raw[(y * w + x) * 2];
      p[0] = static_cast<uint8_t>(50 + y * 4 + x), p[1] = 128, p[2] = static_cast<uint8_t>(51 + y * 4 + x), p[3] = 90;
    }
  }
  auto im = ToMono8(V4L2_PIX_FMT_YUYV, w, h, 0, raw.data(), raw.size());
  ASSERT_TRUE(im.ok());
  EXPECT_EQ(im->data, (std::vector<uint8_t>{50, 51, 52, 53, 54, 55, 56, 57}));
}

TEST(V4L2Convert, MjpegDecodesToGreyAndChecksItsSize) {
  cv::Mat grey(40, 64, CV_8UC1);
  for (int y = 0; y < grey.rows; ++y) {
    for (int x = 0; x < grey.cols; ++x) grey.at<uint8_t>(y, x) = static_cast<uint8_t>(2 * x + y);
  }
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", grey, jpeg, {cv::IMWRITE_JPEG_QUALITY, 98}));
  auto im = ToMono8(V4L2_PIX_FMT_MJPEG, 64, 40, 0, jpeg.data(), jpeg.size());
  ASSERT_TRUE(im.ok()) << im.status().ToString();
  double worst = 0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 64; ++x) worst = std::max(worst, std::abs(double(im->data[y * 64 + x]) - grey.at<uint8_t>(y, x)));
  }
  EXPECT_LE(worst, 4.0);                                                                // JPEG at quality 98 on a smooth ramp.
  EXPECT_FALSE(ToMono8(V4L2_PIX_FMT_MJPEG, 80, 40, 0, jpeg.data(), jpeg.size()).ok());  // Not the stream's size.
  auto broken = ToMono8(V4L2_PIX_FMT_MJPEG, 64, 40, 0, jpeg.data(), 20);
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.status().message().find("does not decode"), std::string::npos);
  EXPECT_FALSE(ToMono8(V4L2_PIX_FMT_RGB24, 4, 4, 0, jpeg.data(), jpeg.size()).ok());
}

TEST(V4L2Timestamps, CorrectedToMidExposure) {
  v4l2_buffer b{};
  b.timestamp.tv_sec = 100;
  b.timestamp.tv_usec = 500'000;
  const int64_t t = 100'500'000'000;
  const int64_t exposure = 4'000'000, readout = 10'000'000, dequeue = t + 2'000'000;
  bool clock_ok = false;
  b.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
  EXPECT_EQ(MidExposureNs(b, exposure, readout, dequeue, &clock_ok), t - readout - exposure / 2);
  EXPECT_TRUE(clock_ok);
  b.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  EXPECT_EQ(MidExposureNs(b, exposure, readout, dequeue, &clock_ok), t + exposure / 2);
  // Another clock (unknown / copy): the dequeue time stands in.
  b.flags = V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN;
  EXPECT_EQ(MidExposureNs(b, exposure, readout, dequeue, &clock_ok), dequeue - readout - exposure / 2);
  EXPECT_FALSE(clock_ok);
}

TEST(V4L2Options, FourccNamesAndValidation) {
  EXPECT_EQ(FourccFromName("GREY"), V4L2_PIX_FMT_GREY);
  EXPECT_EQ(FourccFromName("MJPG"), V4L2_PIX_FMT_MJPEG);
  EXPECT_EQ(FourccName(V4L2_PIX_FMT_YUYV), "YUYV");
  V4L2CameraOptions o;
  EXPECT_TRUE(o.Validate().ok());  // The reference rig's four devices.
  o.devices.clear();
  EXPECT_NE(o.Validate().message().find("no V4L2 device"), std::string::npos);
  o.devices = {"/dev/video0"};
  EXPECT_TRUE(o.Validate().ok());
  o.format = "RGB3";
  EXPECT_NE(o.Validate().message().find("'RGB3'"), std::string::npos);
  // A device that is not there: the error names the camera and its path.
  o.format = "GREY";
  o.devices = {"/dev/omni_test_no_such_video"};
  auto cams = V4L2Cameras::Open(o);
  ASSERT_FALSE(cams.ok());
  EXPECT_NE(cams.status().message().find("camera 0 (/dev/omni_test_no_such_video): cannot open"), std::string::npos) << cams.status().message();
}

// The host trigger grid: 40 Hz for 0.5 s. Edges follow the grid (no accumulated drift) and count
// up by one. Sleep latency on a loaded machine can move an edge, so the bound is loose (10 ms);
// the point is that edge k stays near start + k * period however late earlier ones were.
TEST(TriggerGrid, EdgesFollowTheGridOnTheHostClock) {
  const int64_t start = HostNowNs() + 20'000'000;
  TriggerGrid grid(40.0, 1000.0, start);
  std::atomic<bool> stop{false};
  int rises = 0;
  std::vector<TriggerEdge> edges;
  TriggerEdge e;
  while (edges.size() < 20 && grid.NextRise(stop, &e, [&] { ++rises; })) {
    edges.push_back(e);
    grid.SleepToFall();
  }
  ASSERT_EQ(edges.size(), 20u);
  EXPECT_EQ(rises, 20);
  // A loop late by a whole period skips that pulse (counted), so the count is the grid index.
  EXPECT_EQ(edges.back().count, 19u + grid.missed());
  for (size_t k = 0; k < edges.size(); ++k) {
    if (k > 0) {
      EXPECT_GT(edges[k].count, edges[k - 1].count);
    }
    EXPECT_NEAR((edges[k].stamp_ns - start) * 1e-6, 25.0 * edges[k].count, 10.0) << k;
  }
  stop = true;
  EXPECT_FALSE(grid.NextRise(stop, &e, [] {}));
}

// The MCU protocol carries trigger edges beside the IMU: they come out mapped to the host clock.
TEST(ImuLinkTriggers, McuEdgesAreMappedToTheHostClock) {
  ImuLink link(LinkProtocol::kOmnikit);
  std::vector<LinkImuSample> samples;
  std::vector<TriggerEdge> edges;
  uint8_t buf[OMK_MAX_FRAME];
  const int64_t host0 = 1'000'000'000'000, mcu0_us = 3'000'000;  // The MCU clock is 3 s at host0.
  uint8_t seq = 0, trigger_seq = 0;                              // Per type.
  for (int k = 0; k < 200; ++k) {                                // 200 IMU samples at 500 Hz, a trigger every 25.
    omk_raw_imu m{};
    m.mcu_time_us = static_cast<uint64_t>(mcu0_us + 2000 * k);
    m.gyro_scale = 1e-3f, m.accel_scale = 1e-2f;
    size_t n = omk_encode_raw_imu(&m, seq++, buf, sizeof(buf));
    const int64_t recv = host0 + 2'000'000LL * k + 300'000;  // 0.3 ms on the wire.
    link.Feed(buf, n, recv, &samples, &edges);
    if (k % 25 == 10) {
      omk_trigger t{};
      t.mcu_time_us = m.mcu_time_us + 500;
      t.count = static_cast<uint32_t>(k / 25);
      n = omk_encode_trigger(&t, trigger_seq++, buf, sizeof(buf));
      link.Feed(buf, n, recv + 500'000, &samples, &edges);
    }
  }
  ASSERT_EQ(edges.size(), 8u);
  for (size_t i = 0; i < edges.size(); ++i) {
    EXPECT_EQ(edges[i].count, i);
    const int64_t truth = host0 + 2'000'000LL * (25 * i + 10) + 500'000;  // On the host clock, without the wire latency.
    EXPECT_NEAR((edges[i].stamp_ns - truth) * 1e-6, 0.3, 0.05) << i;      // The one-way fit keeps the 0.3 ms minimum latency.
  }
  EXPECT_EQ(link.stats().triggers, 8u);
  EXPECT_EQ(link.stats().lost, 0u);
}

TEST(ReplayFaults, ParseAndRefuse) {
  auto f = ParseReplayFault("late:1:60:40");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->kind, ReplayFault::Kind::kLate);
  EXPECT_EQ(f->camera, 1);
  EXPECT_EQ(f->edge, 60);
  EXPECT_EQ(f->late_ms, 40);
  EXPECT_EQ(ParseReplayFault("stop:3:150")->kind, ReplayFault::Kind::kStop);
  for (const char* bad : {"", "drop", "drop:1", "drop:-1:3", "drop:1:2.5", "late:1:2", "late:1:2:-5", "burn:1:2"}) {
    auto r = ParseReplayFault(bad);
    EXPECT_FALSE(r.ok()) << bad;
    if (!r.ok()) {
      EXPECT_NE(r.status().message().find("drop:CAM:EDGE"), std::string::npos);
    }
  }
}

}  // namespace
}  // namespace omni::recorder
