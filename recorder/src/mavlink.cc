#include "omni/recorder/mavlink.h"

#include <cstring>

namespace omni::recorder {
namespace {

constexpr size_t kHeader = 10;  // magic, len, incompat, compat, seq, sysid, compid, msgid (3).
constexpr size_t kSignature = 13;
constexpr uint8_t kIncompatSigned = 0x01;

template <typename T>
void Put(std::vector<uint8_t>* p, size_t off, T v) {
  std::memcpy(p->data() + off, &v, sizeof(T));  // MAVLink is little endian, as this host.
}
template <typename T>
T Get(const std::vector<uint8_t>& p, size_t off) {
  T v;
  std::memcpy(&v, p.data() + off, sizeof(T));
  return v;
}

}  // namespace

uint16_t MavlinkCrc(const uint8_t* data, size_t n, uint16_t crc) {
  for (size_t i = 0; i < n; ++i) {
    uint8_t tmp = static_cast<uint8_t>(data[i] ^ static_cast<uint8_t>(crc & 0xFF));
    tmp = static_cast<uint8_t>(tmp ^ (tmp << 4));
    crc = static_cast<uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
  }
  return crc;
}

std::optional<MessageInfo> KnownMessage(uint32_t msgid) {
  switch (msgid) {
    case kMsgHighresImu: return MessageInfo{93, 63};
    case kMsgTimesync: return MessageInfo{34, 18};
    case kMsgOdometry: return MessageInfo{91, 233};
    default: return std::nullopt;
  }
}

std::vector<uint8_t> EncodeMavlink2(uint32_t msgid, std::vector<uint8_t> payload, uint8_t seq, uint8_t sysid, uint8_t compid) {
  while (payload.size() > 1 && payload.back() == 0) payload.pop_back();  // Trailing zeros go (one byte stays).
  std::vector<uint8_t> f(kHeader + payload.size());
  const uint8_t header[kHeader] = {kMavlink2Magic, static_cast<uint8_t>(payload.size()), 0, 0, seq, sysid, compid,
                                   static_cast<uint8_t>(msgid), static_cast<uint8_t>(msgid >> 8), static_cast<uint8_t>(msgid >> 16)};
  std::memcpy(f.data(), header, kHeader);
  if (!payload.empty()) std::memcpy(f.data() + kHeader, payload.data(), payload.size());
  uint16_t crc = MavlinkCrc(f.data() + 1, f.size() - 1);
  const auto info = KnownMessage(msgid);
  const uint8_t extra = info ? info->crc_extra : 0;
  crc = MavlinkCrc(&extra, 1, crc);
  f.push_back(static_cast<uint8_t>(crc));
  f.push_back(static_cast<uint8_t>(crc >> 8));
  return f;
}

std::vector<uint8_t> EncodeHighresImu(const HighresImu& m) {
  std::vector<uint8_t> p(63, 0);
  Put(&p, 0, m.time_usec);
  for (int i = 0; i < 3; ++i) Put(&p, 8 + 4 * i, m.acc[i]);
  for (int i = 0; i < 3; ++i) Put(&p, 20 + 4 * i, m.gyro[i]);
  for (int i = 0; i < 3; ++i) Put(&p, 32 + 4 * i, m.mag[i]);
  Put(&p, 44, m.abs_pressure);
  Put(&p, 48, m.diff_pressure);
  Put(&p, 52, m.pressure_alt);
  Put(&p, 56, m.temperature);
  Put(&p, 60, m.fields_updated);
  p[62] = m.id;
  return p;
}

Result<HighresImu> DecodeHighresImu(const std::vector<uint8_t>& p) {
  if (p.size() < 63) return DataLossError("HIGHRES_IMU payload of " + std::to_string(p.size()) + " bytes (63 expected)");
  HighresImu m;
  m.time_usec = Get<uint64_t>(p, 0);
  for (int i = 0; i < 3; ++i) m.acc[i] = Get<float>(p, 8 + 4 * i);
  for (int i = 0; i < 3; ++i) m.gyro[i] = Get<float>(p, 20 + 4 * i);
  for (int i = 0; i < 3; ++i) m.mag[i] = Get<float>(p, 32 + 4 * i);
  m.abs_pressure = Get<float>(p, 44);
  m.diff_pressure = Get<float>(p, 48);
  m.pressure_alt = Get<float>(p, 52);
  m.temperature = Get<float>(p, 56);
  m.fields_updated = Get<uint16_t>(p, 60);
  m.id = p[62];
  return m;
}

// Wire order: the non-extension fields by size (u64, then the floats, then the u8s), then the
// extensions as declared.
std::vector<uint8_t> EncodeOdometry(const Odometry& m) {
  std::vector<uint8_t> p(233, 0);
  Put(&p, 0, m.time_usec);
  const float f[13] = {m.x, m.y, m.z, m.q[0], m.q[1], m.q[2], m.q[3], m.vx, m.vy, m.vz, m.rollspeed, m.pitchspeed, m.yawspeed};
  for (int i = 0; i < 13; ++i) Put(&p, 8 + 4 * i, f[i]);
  for (int i = 0; i < 21; ++i) Put(&p, 60 + 4 * i, m.pose_covariance[i]);
  for (int i = 0; i < 21; ++i) Put(&p, 144 + 4 * i, m.velocity_covariance[i]);
  p[228] = m.frame_id;
  p[229] = m.child_frame_id;
  p[230] = m.reset_counter;
  p[231] = m.estimator_type;
  p[232] = static_cast<uint8_t>(m.quality);
  return p;
}

Result<Odometry> DecodeOdometry(const std::vector<uint8_t>& p) {
  if (p.size() < 233) return DataLossError("ODOMETRY payload of " + std::to_string(p.size()) + " bytes (233 expected)");
  Odometry m;
  m.time_usec = Get<uint64_t>(p, 0);
  float* f[13] = {&m.x, &m.y, &m.z, &m.q[0], &m.q[1], &m.q[2], &m.q[3], &m.vx, &m.vy, &m.vz, &m.rollspeed, &m.pitchspeed, &m.yawspeed};
  for (int i = 0; i < 13; ++i) *f[i] = Get<float>(p, 8 + 4 * i);
  for (int i = 0; i < 21; ++i) m.pose_covariance[i] = Get<float>(p, 60 + 4 * i);
  for (int i = 0; i < 21; ++i) m.velocity_covariance[i] = Get<float>(p, 144 + 4 * i);
  m.frame_id = p[228];
  m.child_frame_id = p[229];
  m.reset_counter = p[230];
  m.estimator_type = p[231];
  m.quality = static_cast<int8_t>(p[232]);
  return m;
}

std::vector<uint8_t> EncodeTimesync(const Timesync& m) {
  std::vector<uint8_t> p(18, 0);
  Put(&p, 0, m.tc1);
  Put(&p, 8, m.ts1);
  p[16] = m.target_system;
  p[17] = m.target_component;
  return p;
}

Result<Timesync> DecodeTimesync(const std::vector<uint8_t>& p) {
  if (p.size() < 18) return DataLossError("TIMESYNC payload of " + std::to_string(p.size()) + " bytes (18 expected)");
  Timesync m;
  m.tc1 = Get<int64_t>(p, 0);
  m.ts1 = Get<int64_t>(p, 8);
  m.target_system = p[16];
  m.target_component = p[17];
  return m;
}

void MavlinkParser::Feed(const uint8_t* data, size_t n, std::vector<MavlinkFrame>* out) {
  buf_.insert(buf_.end(), data, data + n);
  size_t pos = 0;
  while (true) {
    // Find a magic byte.
    size_t start = pos;
    while (pos < buf_.size() && buf_[pos] != kMavlink2Magic) ++pos;
    stats_.bytes_skipped += pos - start;
    if (buf_.size() - pos < kHeader) break;
    const uint8_t* h = buf_.data() + pos;
    const size_t len = h[1];
    const bool is_signed = (h[2] & kIncompatSigned) != 0;
    const uint32_t msgid = h[7] | (h[8] << 8) | (h[9] << 16);
    const auto info = KnownMessage(msgid);
    if ((h[2] & ~kIncompatSigned) != 0 || !info || len > info->length) {
      // Unknown incompatibility flags or message, or too long: cannot be checked; resync.
      if (!info) ++stats_.unknown;
      ++pos, ++stats_.bytes_skipped;
      continue;
    }
    const size_t size = kHeader + len + 2 + (is_signed ? kSignature : 0);
    if (buf_.size() - pos < size) break;  // Wait for the rest.
    uint16_t crc = MavlinkCrc(h + 1, kHeader - 1 + len);
    crc = MavlinkCrc(&info->crc_extra, 1, crc);
    const uint16_t got = static_cast<uint16_t>(h[kHeader + len] | (h[kHeader + len + 1] << 8));
    if (crc != got) {
      ++stats_.crc_errors;
      ++pos, ++stats_.bytes_skipped;
      continue;
    }
    MavlinkFrame f;
    f.seq = h[4], f.sysid = h[5], f.compid = h[6], f.msgid = msgid, f.is_signed = is_signed;
    f.payload.assign(h + kHeader, h + kHeader + len);
    f.payload.resize(info->length, 0);  // Truncated trailing zeros come back.
    out->push_back(std::move(f));
    ++stats_.frames;
    pos += size;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos));
}

}  // namespace omni::recorder
