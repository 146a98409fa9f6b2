// The flight-controller link: MAVLink 2 framing against a frame built by hand from the
// specification, round trips with trailing-zero truncation, a stream with garbage and corrupted
// frames through a real pseudo-terminal (termios raw mode), and the drift-aware clock mapping.
#include <gtest/gtest.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "omni/recorder/clock_sync.h"
#include "omni/recorder/imu_link.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/mavlink_link.h"
#include "omni/recorder/serial.h"

namespace omni::recorder {
namespace {

TEST(Mavlink, CrcIsX25) {
  const char* check = "123456789";
  EXPECT_EQ(MavlinkCrc(reinterpret_cast<const uint8_t*>(check), 9), 0x6F91);  // CRC-16/MCRF4XX check value.
}

TEST(Mavlink, FrameLayoutFollowsTheSpecification) {
  Timesync t;
  t.tc1 = 0;
  t.ts1 = 0x0102030405060708;
  const auto f = EncodeMavlink2(kMsgTimesync, EncodeTimesync(t), 9, 1, 191);
  // magic, len (16: the two zero extension bytes truncated), flags 0 0, seq, sys, comp, msgid 111.
  ASSERT_GE(f.size(), 10u + 16 + 2);
  EXPECT_EQ(f[0], 0xFD);
  EXPECT_EQ(f[1], 16);
  EXPECT_EQ(f[4], 9);
  EXPECT_EQ(f[5], 1);
  EXPECT_EQ(f[6], 191);
  EXPECT_EQ(f[7], 111);
  EXPECT_EQ(f[8], 0);
  EXPECT_EQ(f[10 + 8], 0x08);  // ts1, little endian, after tc1.
  // The checksum by hand: CRC over everything after the magic, then CRC_EXTRA 34.
  uint16_t crc = MavlinkCrc(f.data() + 1, 9 + 16);
  const uint8_t extra = 34;
  crc = MavlinkCrc(&extra, 1, crc);
  EXPECT_EQ(f[26], crc & 0xFF);
  EXPECT_EQ(f[27], crc >> 8);
}

TEST(Mavlink, HighresImuRoundTripsThroughTruncation) {
  HighresImu m;
  m.time_usec = 123456789;
  m.acc[2] = -9.81f;
  m.gyro[0] = 0.25f;  // The rest zero: the frame is truncated after gyro x.
  auto f = EncodeMavlink2(kMsgHighresImu, EncodeHighresImu(m), 0, 1, 1);
  EXPECT_LT(f.size(), 10u + 63 + 2);
  MavlinkParser p;
  std::vector<MavlinkFrame> out;
  p.Feed(f.data(), f.size(), &out);
  ASSERT_EQ(out.size(), 1u);
  ASSERT_EQ(out[0].payload.size(), 63u);
  auto back = DecodeHighresImu(out[0].payload);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->time_usec, m.time_usec);
  EXPECT_EQ(back->acc[2], m.acc[2]);
  EXPECT_EQ(back->gyro[0], m.gyro[0]);
  EXPECT_EQ(back->gyro[1], 0.f);
  EXPECT_FALSE(DecodeHighresImu({1, 2, 3}).ok());
}

// 500 HIGHRES_IMU frames (1 s at 500 Hz) and TIMESYNCs written into a pseudo-terminal with
// garbage, a corrupted frame every 100 and an unknown message; read back through SerialPort.
// The link live mode sends ODOMETRY through: a frame sent arrives whole at the UDP peer, and the
// peer's TIMESYNC request is answered from the same socket with the given clock and its ts1 echoed.
TEST(MavlinkLink, SendsOverUdpAndAnswersTimesync) {
  const int peer = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(peer, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(peer, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  socklen_t n = sizeof(a);
  ASSERT_EQ(getsockname(peer, reinterpret_cast<sockaddr*>(&a), &n), 0);
  auto link = MavlinkLink::Open("udp:127.0.0.1:" + std::to_string(ntohs(a.sin_port)));
  ASSERT_TRUE(link.ok()) << link.status().ToString();
  Odometry odo;
  odo.time_usec = 123456789;
  odo.x = 1.5f;
  ASSERT_TRUE((*link)->Send(EncodeMavlink2(kMsgOdometry, EncodeOdometry(odo), 7, 1, 197)).ok());
  (*link)->StartTimesyncResponder([] { return int64_t{42'000'000'000}; }, 1, 197);
  // Receive the ODOMETRY, learn the link's address from it, and ask it for the time.
  auto receive = [&](sockaddr_in* from) {
    std::vector<MavlinkFrame> frames;
    MavlinkParser parser;
    std::vector<uint8_t> buf(2048);
    for (int tries = 0; tries < 200 && frames.empty(); ++tries) {  // Up to 2 s.
      pollfd p{peer, POLLIN, 0};
      if (poll(&p, 1, 10) <= 0) continue;
      socklen_t len = sizeof(*from);
      const ssize_t got = recvfrom(peer, buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(from), &len);
      if (got > 0) parser.Feed(buf.data(), static_cast<size_t>(got), &frames);
    }
    return frames;
  };
  sockaddr_in link_addr{};
  std::vector<MavlinkFrame> frames = receive(&link_addr);
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].msgid, kMsgOdometry);
  auto back = DecodeOdometry(frames[0].payload);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->time_usec, 123456789u);
  EXPECT_EQ(back->x, 1.5f);
  Timesync req;
  req.ts1 = 777;
  const auto out = EncodeMavlink2(kMsgTimesync, EncodeTimesync(req), 0, 1, 1);
  ASSERT_EQ(sendto(peer, out.data(), out.size(), 0, reinterpret_cast<const sockaddr*>(&link_addr), sizeof(link_addr)),
            static_cast<ssize_t>(out.size()));
  sockaddr_in from{};
  frames = receive(&from);
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].msgid, kMsgTimesync);
  auto reply = DecodeTimesync(frames[0].payload);
  ASSERT_TRUE(reply.ok());
  EXPECT_EQ(reply->tc1, 42'000'000'000);
  EXPECT_EQ(reply->ts1, 777);
  // The responder counts a reply after sending it: wait for the count (up to 2 s), not for time.
  for (int tries = 0; tries < 200 && (*link)->timesync_replies.load() == 0; ++tries) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ((*link)->timesync_replies.load(), 1u);
  (*link)->StopResponder();
  close(peer);
  // Bad addresses are refused, naming what is wrong.
  for (const char* bad : {"udp:127.0.0.1", "udp:127.0.0.1:0", "udp:127.0.0.1:70000", "udp:localhost:14540", "tcp:1.2.3.4:5"}) {
    auto r = MavlinkLink::Open(bad);
    EXPECT_FALSE(r.ok()) << bad;
  }
}

TEST(FcLink, ImuStreamOverAPseudoTerminal) {
  int master = -1, slave = -1;
  char name[256];
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  auto port = SerialPort::Open(name, 921600);
  ASSERT_TRUE(port.ok()) << port.status().ToString();
  close(slave);  // The port has its own descriptor.
  std::vector<uint8_t> stream;
  std::mt19937 rng(1);
  int corrupted = 0;
  for (int k = 0; k < 500; ++k) {
    HighresImu m;
    m.time_usec = 1'000'000 + 2000ull * k;
    m.acc[0] = 0.01f * k, m.acc[2] = -9.81f, m.gyro[1] = 0.001f * k, m.temperature = 35;
    m.fields_updated = 0x3F;
    auto f = EncodeMavlink2(kMsgHighresImu, EncodeHighresImu(m), static_cast<uint8_t>(k), 1, 1);
    if (k % 100 == 50) f[12] ^= 0x40, ++corrupted;
    for (int g = std::uniform_int_distribution<int>(0, 5)(rng); g > 0; --g) stream.push_back(static_cast<uint8_t>(rng()));
    stream.insert(stream.end(), f.begin(), f.end());
    if (k % 50 == 0) {
      const auto t = EncodeMavlink2(kMsgTimesync, EncodeTimesync({1000 + k, 77, 0, 0}), 0, 1, 1);
      stream.insert(stream.end(), t.begin(), t.end());
      const auto u = EncodeMavlink2(0 /* HEARTBEAT, unknown here */, {0, 0, 0, 0, 2, 3, 81, 4, 3}, 0, 1, 1);
      stream.insert(stream.end(), u.begin(), u.end());
    }
  }
  std::thread writer([&] {
    for (size_t off = 0; off < stream.size(); off += 4096) {
      const size_t n = std::min<size_t>(4096, stream.size() - off);
      ASSERT_EQ(write(master, stream.data() + off, n), static_cast<ssize_t>(n));
    }
  });
  MavlinkParser parser;
  std::vector<MavlinkFrame> frames;
  uint8_t buf[1024];
  size_t total = 0;
  for (int idle = 0; idle < 20 && total < stream.size();) {
    auto n = port->Read(buf, sizeof(buf), 50);
    ASSERT_TRUE(n.ok()) << n.status().ToString();
    if (*n == 0) {
      ++idle;
      continue;
    }
    total += *n;
    parser.Feed(buf, *n, &frames);
  }
  writer.join();
  EXPECT_EQ(total, stream.size());  // Raw mode: every byte unchanged.
  int imu = 0, sync = 0;
  uint64_t last_t = 0;
  for (const auto& f : frames) {
    if (f.msgid == kMsgHighresImu) {
      auto m = DecodeHighresImu(f.payload);
      ASSERT_TRUE(m.ok());
      const int k = static_cast<int>((m->time_usec - 1'000'000) / 2000);
      EXPECT_FLOAT_EQ(m->acc[0], 0.01f * k);
      EXPECT_FLOAT_EQ(m->gyro[1], 0.001f * k);
      EXPECT_GT(m->time_usec, last_t);
      last_t = m->time_usec;
      ++imu;
    } else if (f.msgid == kMsgTimesync) {
      auto t = DecodeTimesync(f.payload);
      ASSERT_TRUE(t.ok());
      EXPECT_EQ(t->ts1, 77);
      ++sync;
    }
  }
  EXPECT_EQ(imu, 500 - corrupted);
  EXPECT_EQ(sync, 10);
  EXPECT_GE(parser.stats().crc_errors, static_cast<uint64_t>(corrupted));
  EXPECT_GE(parser.stats().unknown, 10u);
  std::printf("%d IMU frames, %d TIMESYNC; %llu CRC errors, %llu unknown, %llu bytes skipped\n", imu, sync,
              static_cast<unsigned long long>(parser.stats().crc_errors), static_cast<unsigned long long>(parser.stats().unknown),
              static_cast<unsigned long long>(parser.stats().bytes_skipped));
  close(master);
  EXPECT_FALSE(SerialPort::Open(name, 12345).ok());            // Unsupported baud.
  EXPECT_FALSE(SerialPort::Open("/dev/null", 115200).ok());    // Not a tty.
  EXPECT_FALSE(SerialPort::Open("/nonexistent/tty", 115200).ok());
}

// A device clock 80 ppm fast with an offset; one-way pairs arrive 0.2 ms + exponential(0.5 ms)
// late. The fit follows the fastest arrivals: after 20 s the mapping is within 30 us (measured
// 10.6) of the device time + the 0.2 ms floor, and the drift within 3 ppm.
TEST(ClockFit, FollowsOffsetAndDriftThroughJitter) {
  std::mt19937 rng(2);
  std::exponential_distribution<double> jitter(1.0 / 0.5e-3);
  ClockFit fit(30.0);
  EXPECT_FALSE(fit.Map(0).has_value());
  const double drift = 80e-6, offset = 1234.5678;
  auto host_of = [&](double dev_s) { return (offset + dev_s * (1 + drift)); };
  for (int k = 0; k < 20 * 500; ++k) {
    const double dev = 5.0 + k * 0.002;
    const double host = host_of(dev) + 0.2e-3 + jitter(rng);
    fit.Add(static_cast<int64_t>(dev * 1e9), static_cast<int64_t>(host * 1e9));
  }
  double worst = 0;
  for (double dev = 5.0; dev < 25.0; dev += 0.37) {
    const auto h = fit.Map(static_cast<int64_t>(dev * 1e9));
    ASSERT_TRUE(h.has_value());
    worst = std::max(worst, std::abs(*h * 1e-9 - (host_of(dev) + 0.2e-3)));
  }
  std::printf("worst mapping error %.1f us, drift %.2f ppm (true 80)\n", worst * 1e6, fit.drift_ppm());
  EXPECT_LT(worst, 30e-6);
  EXPECT_NEAR(fit.drift_ppm(), 80.0, 3.0);
  // TIMESYNC round trips with symmetric latency map to the midpoint: no floor.
  ClockFit rt;
  for (int k = 0; k < 100; ++k) {
    const double send = 100.0 + k * 0.1, one_way = 0.3e-3;
    const double dev = (send + one_way - offset) / (1 + drift);
    rt.AddRoundTrip(static_cast<int64_t>(send * 1e9), static_cast<int64_t>(dev * 1e9), static_cast<int64_t>((send + 2 * one_way) * 1e9));
  }
  const double dev = (105.0 - offset) / (1 + drift);
  EXPECT_NEAR(*rt.Map(static_cast<int64_t>(dev * 1e9)) * 1e-9, 105.0, 2e-6);
}

// 10 s of a PX4 streaming HIGHRES_IMU at 500 Hz, its clock 50 ppm slow and 3 s behind; frames
// reach the host 0.3 ms + exponential(0.3 ms) late, in chunks; TIMESYNC round trips every
// 100 ms. Every sample comes out, mapped to the host time it was taken within 50 us.
TEST(ImuLink, MavlinkSamplesMappedToHostTime) {
  std::mt19937 rng(8);
  std::exponential_distribution<double> lat(1.0 / 0.3e-3);
  std::uniform_real_distribution<double> sym(0.35e-3, 0.45e-3);
  const double drift = -50e-6, behind = 3.0;
  auto fc_of = [&](double host_s) { return (host_s - behind) * (1 + drift); };
  ImuLink link(LinkProtocol::kMavlink, 30.0, /*imu_rate_hz=*/500.0);
  std::vector<LinkImuSample> out;
  std::vector<std::pair<double, double>> truth;  // fc time -> host time.
  std::vector<uint8_t> chunk;
  double chunk_recv = 0;
  uint8_t seq = 0, sync_seq = 0;
  for (int k = 0; k < 5000; ++k) {
    const double host = 10.0 + k * 0.002, fc = fc_of(host);
    HighresImu m;
    m.time_usec = static_cast<uint64_t>(std::llround(fc * 1e6));
    m.gyro[2] = 0.001f * static_cast<float>(k % 100);
    m.acc[2] = -9.81f;
    truth.push_back({m.time_usec * 1e-6, host});
    const auto f = EncodeMavlink2(kMsgHighresImu, EncodeHighresImu(m), seq++, 1, 1);
    chunk.insert(chunk.end(), f.begin(), f.end());
    chunk_recv = host + 0.3e-3 + lat(rng);
    if (k % 50 == 0) {  // A TIMESYNC exchange: our request, the FC's reply.
      const double send = host, one_way = sym(rng);
      auto req = link.TimesyncRequest(static_cast<int64_t>(send * 1e9), sync_seq++);
      EXPECT_EQ(req[7], 111);
      const auto reply = EncodeMavlink2(kMsgTimesync, EncodeTimesync({static_cast<int64_t>(fc_of(send + one_way) * 1e9), static_cast<int64_t>(send * 1e9), 0, 0}), 0, 1, 1);
      // Read as it arrives (a prompt reader), except every 5th, which waits with the next
      // frames in the driver's buffer: its round trip is long and must not be used.
      if ((k / 50) % 5 == 4) {
        chunk.insert(chunk.end(), reply.begin(), reply.end());
      } else {
        link.Feed(reply.data(), reply.size(), static_cast<int64_t>((send + 2 * one_way) * 1e9), &out);
      }
    }
    if (k % 4 == 3) {  // The driver hands over a few frames at a time.
      link.Feed(chunk.data(), chunk.size(), static_cast<int64_t>(chunk_recv * 1e9), &out);
      chunk.clear();
    }
  }
  link.Feed(chunk.data(), chunk.size(), static_cast<int64_t>(chunk_recv * 1e9), &out);
  ASSERT_EQ(out.size(), 5000u);
  EXPECT_EQ(link.stats().timesync_replies, 100u);
  EXPECT_EQ(link.stats().lost, 0u);
  double worst = 0;
  for (size_t i = 500; i < out.size(); ++i) {  // After the first second of pairs.
    worst = std::max(worst, std::abs(out[i].host_ns * 1e-9 - truth[i].second));
    EXPECT_EQ(out[i].device_ns, static_cast<int64_t>(std::llround(truth[i].first * 1e6)) * 1000);
  }
  std::printf("worst host-time error %.1f us, drift %.1f ppm (true %.1f)\n", worst * 1e6, link.drift_ppm(), -drift / (1 + drift) * 1e6);
  EXPECT_LT(worst, 50e-6);
  EXPECT_FLOAT_EQ(static_cast<float>(out[7].gyro.z()), 0.007f);
}

TEST(ImuLink, FirmwareRawImuWithScalesLossAndRepeats) {
  ImuLink link(LinkProtocol::kOmnikit, 30.0, /*imu_rate_hz=*/500.0);
  std::vector<LinkImuSample> out;
  std::vector<uint8_t> bytes;
  for (uint32_t k = 0; k < 100; ++k) {
    if (k == 40) continue;  // Lost on the line.
    omk_raw_imu m{};
    m.mcu_time_us = 5'000'000 + 2000ull * k;
    m.gyro[0] = static_cast<int16_t>(k), m.accel[2] = -2048;
    m.gyro_scale = 0.001f, m.accel_scale = 9.80665f / 2048;
    uint8_t buf[OMK_MAX_FRAME];
    const size_t n = omk_encode_raw_imu(&m, static_cast<uint8_t>(k), buf, sizeof(buf));
    bytes.insert(bytes.end(), buf, buf + n);
    if (k == 60) bytes.insert(bytes.end(), buf, buf + n);  // Sent twice: the repeat is dropped.
  }
  link.Feed(bytes.data(), bytes.size(), 1'000'000'000, &out);
  ASSERT_EQ(out.size(), 99u);
  EXPECT_EQ(link.stats().lost, 1u);  // The sample at 40 (a 4 ms gap in MCU time).
  EXPECT_EQ(link.stats().link_frames_lost, 1u + 255u);  // The gap at 40; the repeat's sequence looks like a wrap.
  EXPECT_EQ(link.stats().not_monotonic, 1u);
  EXPECT_NEAR(out[10].gyro.x(), 0.010, 1e-6);
  EXPECT_NEAR(out[10].accel.z(), -9.80665, 1e-4);
}

}  // namespace
}  // namespace omni::recorder
