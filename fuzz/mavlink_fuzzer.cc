// libFuzzer target: arbitrary bytes as what arrives on the flight controller's serial port or the
// ODOMETRY socket, through the streaming MAVLink 2 parser (fed in pieces whose sizes the input
// chooses) and the decoders of every message it knows (HIGHRES_IMU, TIMESYNC, ODOMETRY).
// Properties: a decoded message encodes and decodes again to the same fields, and a frame the
// parser accepts, encoded again, parses to the same message id and payload.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "omni/recorder/mavlink.h"

using namespace omni::recorder;

namespace {
// Field by field, bit for bit (NaN payloads included; structs have padding, so not memcmp of all).
#define SAME(a, b, f) \
  if (std::memcmp(&(a).f, &(b).f, sizeof((a).f)) != 0) std::abort()
void SameBits(const HighresImu& a, const HighresImu& b) {
  SAME(a, b, time_usec); SAME(a, b, acc); SAME(a, b, gyro); SAME(a, b, mag); SAME(a, b, abs_pressure);
  SAME(a, b, diff_pressure); SAME(a, b, pressure_alt); SAME(a, b, temperature); SAME(a, b, fields_updated); SAME(a, b, id);
}
void SameBits(const Timesync& a, const Timesync& b) {
  SAME(a, b, tc1); SAME(a, b, ts1); SAME(a, b, target_system); SAME(a, b, target_component);
}
void SameBits(const Odometry& a, const Odometry& b) {
  SAME(a, b, time_usec); SAME(a, b, frame_id); SAME(a, b, child_frame_id); SAME(a, b, x); SAME(a, b, y); SAME(a, b, z);
  SAME(a, b, q); SAME(a, b, vx); SAME(a, b, vy); SAME(a, b, vz); SAME(a, b, rollspeed); SAME(a, b, pitchspeed);
  SAME(a, b, yawspeed); SAME(a, b, pose_covariance); SAME(a, b, velocity_covariance); SAME(a, b, reset_counter);
  SAME(a, b, estimator_type); SAME(a, b, quality);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  MavlinkParser parser;
  std::vector<MavlinkFrame> frames;
  size_t p = 0;
  while (p < size) {
    const size_t n = std::min<size_t>(size - p, 1 + data[p] % 61);
    parser.Feed(data + p, n, &frames);
    p += n;
  }
  for (const MavlinkFrame& f : frames) {
    if (f.msgid == kMsgHighresImu) {
      auto m = DecodeHighresImu(f.payload);
      if (m.ok()) {
        auto again = DecodeHighresImu(EncodeHighresImu(*m));
        if (!again.ok()) std::abort();
        SameBits(*m, *again);
      }
    } else if (f.msgid == kMsgTimesync) {
      auto m = DecodeTimesync(f.payload);
      if (m.ok()) {
        auto again = DecodeTimesync(EncodeTimesync(*m));
        if (!again.ok()) std::abort();
        SameBits(*m, *again);
      }
    } else if (f.msgid == kMsgOdometry) {
      auto m = DecodeOdometry(f.payload);
      if (m.ok()) {
        auto again = DecodeOdometry(EncodeOdometry(*m));
        if (!again.ok()) std::abort();
        SameBits(*m, *again);
      }
    }
    if (!f.is_signed && KnownMessage(f.msgid)) {
      MavlinkParser again;
      std::vector<MavlinkFrame> out;
      const std::vector<uint8_t> bytes = EncodeMavlink2(f.msgid, f.payload, f.seq, f.sysid, f.compid);
      again.Feed(bytes.data(), bytes.size(), &out);
      if (out.size() != 1 || out[0].msgid != f.msgid || out[0].payload != f.payload) std::abort();
    }
  }
  return 0;
}
