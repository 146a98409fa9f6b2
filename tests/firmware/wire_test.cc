// The firmware wire protocol on the host: CRC reference value, frame round trips, a stream with
// garbage, truncated and corrupted frames (every good frame recovered, every bad one counted),
// sequence-gap accounting with wrap-around, and the trigger scheduler under a jittery, stalling
// main loop (edges on the fixed grid, no bursts, missed pulses counted).
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "omnikit/wire.h"

namespace {

TEST(Wire, CrcMatchesTheCcittFalseCheckValue) {
  const char* check = "123456789";
  EXPECT_EQ(omk_crc16(reinterpret_cast<const uint8_t*>(check), 9, 0xFFFF), 0x29B1);  // CRC-16/CCITT-FALSE "check".
}

TEST(Wire, PacketsRoundTrip) {
  omk_raw_imu imu{};
  imu.mcu_time_us = 0x0123456789ABCDEFull;
  imu.gyro[0] = -32768, imu.gyro[1] = 1, imu.gyro[2] = 32767;
  imu.accel[0] = -2048, imu.accel[1] = 0, imu.accel[2] = 2048;
  imu.gyro_scale = 0.00106526f, imu.accel_scale = 0.0047884f;
  uint8_t buf[OMK_MAX_FRAME];
  const size_t n = omk_encode_raw_imu(&imu, 7, buf, sizeof(buf));
  ASSERT_EQ(n, OMK_HEADER_SIZE + OMK_RAW_IMU_SIZE + OMK_CRC_SIZE);
  omk_decoder d;
  omk_decoder_init(&d);
  int got = 0;
  for (size_t i = 0; i < n; ++i) got += omk_decoder_feed(&d, buf[i]);
  ASSERT_EQ(got, 1);
  EXPECT_EQ(d.type, OMK_TYPE_RAW_IMU);
  EXPECT_EQ(d.seq, 7);
  omk_raw_imu back{};
  ASSERT_EQ(omk_decode_raw_imu(d.payload, d.len, &back), 0);
  EXPECT_EQ(back.mcu_time_us, imu.mcu_time_us);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(back.gyro[i], imu.gyro[i]);
    EXPECT_EQ(back.accel[i], imu.accel[i]);
  }
  EXPECT_EQ(back.gyro_scale, imu.gyro_scale);
  EXPECT_EQ(back.accel_scale, imu.accel_scale);
  EXPECT_EQ(omk_decode_trigger(d.payload, d.len, nullptr), -1);  // Wrong length for a trigger.

  omk_trigger t{123456789012ull, 4242, 3000};
  const size_t m = omk_encode_trigger(&t, 255, buf, sizeof(buf));
  ASSERT_GT(m, 0u);
  for (size_t i = 0; i < m; ++i) got += omk_decoder_feed(&d, buf[i]);
  ASSERT_EQ(got, 2);
  omk_trigger tb{};
  ASSERT_EQ(omk_decode_trigger(d.payload, d.len, &tb), 0);
  EXPECT_EQ(tb.mcu_time_us, t.mcu_time_us);
  EXPECT_EQ(tb.count, t.count);
  EXPECT_EQ(tb.exposure_us, t.exposure_us);
  EXPECT_EQ(omk_encode_trigger(&t, 0, buf, 10), 0u);  // Does not fit.
  EXPECT_EQ(omk_encode_frame(1, 0, buf, OMK_MAX_PAYLOAD + 1, buf, sizeof(buf)), 0u);
}

// 2000 frames; between them random garbage (including sync bytes and false headers), and every
// 50th frame truncated or with a flipped bit. Every intact frame must come out, in order.
TEST(Wire, StreamRecoversEveryIntactFrame) {
  std::mt19937 rng(3);
  std::vector<uint8_t> stream;
  std::vector<uint64_t> expected;
  int truncated = 0, corrupted = 0;
  for (uint32_t k = 0; k < 2000; ++k) {
    std::uniform_int_distribution<int> garbage_len(0, 12), byte(0, 255);
    for (int g = garbage_len(rng); g > 0; --g) stream.push_back(static_cast<uint8_t>(byte(rng)));
    if (k % 97 == 0) stream.insert(stream.end(), {OMK_SYNC0, OMK_SYNC1, 1, 0, 200});  // A header with a bad length.
    if (k % 89 == 0) stream.insert(stream.end(), {OMK_SYNC0, OMK_SYNC1, 1, 0, 60, 1, 2, 3});  // A false header that swallows the next frame.
    uint8_t buf[OMK_MAX_FRAME];
    omk_trigger t{1000ull * k, k, 0};
    size_t n = omk_encode_trigger(&t, static_cast<uint8_t>(k), buf, sizeof(buf));
    if (k % 50 == 7) {
      n -= 4, ++truncated;  // Cut off.
    } else if (k % 50 == 21) {
      buf[9] ^= 0x10, ++corrupted;  // A flipped bit: the CRC fails.
    } else {
      expected.push_back(t.mcu_time_us);
    }
    stream.insert(stream.end(), buf, buf + n);
  }
  omk_decoder d;
  omk_decoder_init(&d);
  std::vector<uint64_t> got;
  auto take = [&] {
    omk_trigger t{};
    if (d.type == OMK_TYPE_TRIGGER && omk_decode_trigger(d.payload, d.len, &t) == 0) got.push_back(t.mcu_time_us);
  };
  for (uint8_t b : stream) {
    if (!omk_decoder_feed(&d, b)) continue;
    take();
    while (omk_decoder_next(&d)) take();
  }
  // A garbage byte pair can, rarely, look like a valid frame: only real ones are counted here.
  std::vector<uint64_t> real;
  for (uint64_t t : got) {
    if (t % 1000 == 0 && t / 1000 < 2000) real.push_back(t);
  }
  EXPECT_EQ(real, expected);
  EXPECT_GE(d.crc_errors, static_cast<uint32_t>(corrupted));
  EXPECT_GT(d.bad_length, 0u);
  EXPECT_GT(d.skipped, 0u);
  std::printf("%zu of %zu intact frames decoded; %d truncated, %d corrupted; %u CRC errors, %u bad lengths, %u bytes skipped\n",
              real.size(), expected.size(), truncated, corrupted, d.crc_errors, d.bad_length, d.skipped);
}

TEST(Wire, SequenceGapsAreCountedAcrossTheWrap) {
  omk_seq_tracker t{};
  uint32_t lost = 0;
  for (int s : {250, 251, 253, 254, 255, 0, 3, 4}) lost += omk_seq_update(&t, static_cast<uint8_t>(s));
  EXPECT_EQ(lost, 1u + 2u);  // 252; 1 and 2.
  EXPECT_EQ(t.lost, 3u);
}

TEST(Wire, TriggerSchedulerKeepsTheGridUnderJitterAndStalls) {
  omk_trigger_scheduler s;
  ASSERT_EQ(omk_trigger_init(&s, 1000, 50000, 0), -1);
  ASSERT_EQ(omk_trigger_init(&s, 1000, 50000, 50000), -1);
  ASSERT_EQ(omk_trigger_init(&s, 1000, 50000, 1000), 0);  // 20 Hz, 1 ms pulses.
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> step(20, 300);  // Main-loop period with jitter, us.
  std::vector<omk_trigger> edges;
  uint64_t now = 0;
  bool stalled = false;
  while (now < 10'000'000) {  // 10 s.
    now += static_cast<uint64_t>(step(rng));
    if (!stalled && now > 5'000'000) now += 130'000, stalled = true;  // A 130 ms stall: two pulses' periods.
    omk_trigger e{};
    if (omk_trigger_poll(&s, now, &e)) {
      edges.push_back(e);
      EXPECT_TRUE(s.high);
    }
    if (s.high) {
      EXPECT_LT(now - s.edge_us, 1000 + 300u);  // The pulse ends on time (1 ms + one loop).
    }
  }
  ASSERT_GT(edges.size(), 190u);
  int late = 0;
  for (size_t i = 0; i < edges.size(); ++i) {
    const uint64_t grid = 1000 + uint64_t{edges[i].count} * 50000;
    ASSERT_GE(edges[i].mcu_time_us, grid) << i;
    if (edges[i].mcu_time_us - grid > 300) ++late;  // Beyond one loop period: only after the stall.
    if (i > 0) {
      EXPECT_GT(edges[i].count, edges[i - 1].count);                          // No repeats, no bursts.
      EXPECT_GT(edges[i].mcu_time_us - edges[i - 1].mcu_time_us, 1000u);   // Pulses never overlap.
    }
  }
  EXPECT_LE(late, 1);
  // 200 grid points in 10 s: each fired once or was skipped by the stall (one or two, by phase).
  EXPECT_GE(s.missed, 1u);
  EXPECT_LE(s.missed, 2u);
  EXPECT_EQ(edges.size() + s.missed, 200u);
}

// With max_late_us a quarter period, a late loop never fires a pulse that would crowd the next
// one: every pulse is within 12.5 ms of its grid point, pulses are >= 37.5 ms apart.
TEST(Wire, TriggerSchedulerSkipsPulsesLaterThanItsLimit) {
  omk_trigger_scheduler s;
  ASSERT_EQ(omk_trigger_init(&s, 0, 50000, 1000), 0);
  s.max_late_us = 12500;
  std::vector<omk_trigger> edges;
  // Loop wake-ups: on time, 10 ms late (fires late), 40 ms late (skipped), on time.
  for (uint64_t now : {0ull, 50000ull + 10000, 100000ull + 40000, 150000ull, 200000ull}) {
    omk_trigger e{};
    if (omk_trigger_poll(&s, now, &e)) edges.push_back(e);
  }
  ASSERT_EQ(edges.size(), 4u);
  EXPECT_EQ(edges[1].count, 1u);
  EXPECT_EQ(edges[1].mcu_time_us, 60000u);
  EXPECT_EQ(edges[2].count, 3u);  // Pulse 2 skipped.
  EXPECT_EQ(s.missed, 1u);
  for (size_t i = 1; i < edges.size(); ++i) EXPECT_GE(edges[i].mcu_time_us - edges[i - 1].mcu_time_us, 37500u);
}

}  // namespace
