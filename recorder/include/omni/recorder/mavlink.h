#pragma once
// MAVLink 2 on the flight-controller link: framing (CRC-16/MCRF4XX with each message's CRC_EXTRA,
// trailing-zero truncation, optional signature), a streaming parser that resynchronizes over
// garbage, and the messages the recorder and the live mode use: HIGHRES_IMU (#105), TIMESYNC
// (#111) and ODOMETRY (#331, CRC only here). Written from the MAVLink 2 specification; no
// generated headers.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "omni/core/status.h"

namespace omni::recorder {

constexpr uint8_t kMavlink2Magic = 0xFD;
constexpr uint32_t kMsgHighresImu = 105, kMsgTimesync = 111, kMsgOdometry = 331;

struct MavlinkFrame {
  uint8_t seq = 0, sysid = 0, compid = 0;
  uint32_t msgid = 0;
  std::vector<uint8_t> payload;  // Zero-extended to the message's full length.
  bool is_signed = false;
};

// CRC-16/MCRF4XX as MAVLink accumulates it (x25, init 0xFFFF).
uint16_t MavlinkCrc(const uint8_t* data, size_t n, uint16_t crc = 0xFFFF);
// CRC_EXTRA and full payload length of the messages known here; nothing for others.
struct MessageInfo {
  uint8_t crc_extra;
  uint8_t length;
};
std::optional<MessageInfo> KnownMessage(uint32_t msgid);

// A MAVLink 2 frame (unsigned) with the payload's trailing zeros truncated, as senders do.
std::vector<uint8_t> EncodeMavlink2(uint32_t msgid, std::vector<uint8_t> payload, uint8_t seq, uint8_t sysid, uint8_t compid);

struct HighresImu {
  uint64_t time_usec = 0;       // Flight-controller time, us.
  float acc[3] = {0, 0, 0};     // m/s^2.
  float gyro[3] = {0, 0, 0};    // rad/s.
  float mag[3] = {0, 0, 0};     // gauss.
  float abs_pressure = 0, diff_pressure = 0, pressure_alt = 0, temperature = 0;
  uint16_t fields_updated = 0;
  uint8_t id = 0;               // Extension field: IMU instance.
};
std::vector<uint8_t> EncodeHighresImu(const HighresImu& m);  // Payload.
Result<HighresImu> DecodeHighresImu(const std::vector<uint8_t>& payload);

struct Timesync {
  int64_t tc1 = 0;  // 0 in a request; the responder's time (ns) in a reply.
  int64_t ts1 = 0;  // The requester's time (ns), echoed.
  uint8_t target_system = 0, target_component = 0;
};
std::vector<uint8_t> EncodeTimesync(const Timesync& m);
Result<Timesync> DecodeTimesync(const std::vector<uint8_t>& payload);

// ODOMETRY (#331): a visual-inertial estimate for the flight controller (PX4 EKF2 fuses it).
struct Odometry {
  uint64_t time_usec = 0;
  uint8_t frame_id = 20;        // MAV_FRAME_LOCAL_FRD.
  uint8_t child_frame_id = 12;  // MAV_FRAME_BODY_FRD.
  float x = 0, y = 0, z = 0;    // m, in frame_id.
  float q[4] = {1, 0, 0, 0};    // w, x, y, z: body (child) to frame_id.
  float vx = 0, vy = 0, vz = 0; // m/s, in child_frame_id.
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;  // rad/s, body.
  float pose_covariance[21] = {};      // Upper triangle of the 6x6 (x y z roll pitch yaw), row-major; [0] NaN: unknown.
  float velocity_covariance[21] = {};
  uint8_t reset_counter = 0;
  uint8_t estimator_type = 3;   // MAV_ESTIMATOR_TYPE_VIO.
  int8_t quality = -1;          // 0..100, -1 unknown.
};
std::vector<uint8_t> EncodeOdometry(const Odometry& m);
Result<Odometry> DecodeOdometry(const std::vector<uint8_t>& payload);

// Streaming parser. Frames of unknown messages cannot be CRC-checked and are skipped.
class MavlinkParser {
 public:
  void Feed(const uint8_t* data, size_t n, std::vector<MavlinkFrame>* out);
  struct Stats {
    uint64_t frames = 0, crc_errors = 0, unknown = 0, bytes_skipped = 0;
  };
  const Stats& stats() const { return stats_; }

 private:
  std::vector<uint8_t> buf_;
  Stats stats_;
};

}  // namespace omni::recorder
