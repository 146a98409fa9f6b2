#include "omni/recorder/imu_link.h"

#include <algorithm>
#include <cmath>

namespace omni::recorder {

ImuLink::ImuLink(LinkProtocol protocol, double clock_window_s, double imu_rate_hz)
    : protocol_(protocol), one_way_(clock_window_s), round_trip_(clock_window_s), period_ns_(imu_rate_hz > 0 ? static_cast<int64_t>(1e9 / imu_rate_hz) : 0) {
  omk_decoder_init(&omk_);
}

std::vector<uint8_t> ImuLink::TimesyncRequest(int64_t host_ns, uint8_t seq, uint8_t sysid, uint8_t compid) const {
  Timesync t;
  t.tc1 = 0;
  t.ts1 = host_ns;
  return EncodeMavlink2(kMsgTimesync, EncodeTimesync(t), seq, sysid, compid);
}

ClockFit& ImuLink::Fit() { return round_trip_.size() >= 2 ? round_trip_ : one_way_; }

double ImuLink::drift_ppm() { return Fit().drift_ppm(); }

void ImuLink::Emit(int64_t device_ns, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel, int64_t recv_ns, std::vector<LinkImuSample>* out) {
  if (device_ns <= last_device_ns_) {
    ++stats_.not_monotonic;
    return;
  }
  if (last_device_ns_ != INT64_MIN) stats_.lost += SamplesMissing(device_ns - last_device_ns_, period_ns_);
  last_device_ns_ = device_ns;
  one_way_.Add(device_ns, recv_ns);
  LinkImuSample s;
  s.device_ns = device_ns;
  s.gyro = gyro;
  s.accel = accel;
  waiting_.push_back(s);
  ClockFit& fit = Fit();
  if (fit.size() < 2) return;
  for (LinkImuSample& w : waiting_) {
    w.host_ns = Slew(w.device_ns, *fit.Map(w.device_ns));
    out->push_back(w);
    ++stats_.samples;
  }
  waiting_.clear();
}

int64_t ImuLink::Slew(int64_t device_ns, int64_t mapped_ns) {
  if (last_out_device_ns_ != INT64_MIN) {
    const int64_t dd = device_ns - last_out_device_ns_;
    const int64_t predicted = last_out_host_ns_ + dd;
    const int64_t step = std::max<int64_t>(1000, dd / 50);  // 2% of the interval (at least 1 us).
    mapped_ns = std::clamp(mapped_ns, predicted - step, predicted + step);
  }
  last_out_device_ns_ = device_ns;
  last_out_host_ns_ = mapped_ns;
  return mapped_ns;
}

void ImuLink::Feed(const uint8_t* data, size_t n, int64_t recv_ns, std::vector<LinkImuSample>* out, std::vector<TriggerEdge>* triggers) {
  if (protocol_ == LinkProtocol::kMavlink) {
    std::vector<MavlinkFrame> frames;
    mavlink_.Feed(data, n, &frames);
    stats_.crc_errors = mavlink_.stats().crc_errors;
    stats_.bytes_skipped = mavlink_.stats().bytes_skipped;
    for (const MavlinkFrame& f : frames) {
      // MAVLink numbers every frame of a sender: gaps in the IMU sender's sequence are its lost frames.
      if (mav_seq_started_ && f.sysid == mav_sysid_ && f.compid == mav_compid_) {
        stats_.link_frames_lost += static_cast<uint8_t>(f.seq - mav_last_seq_ - 1u);
        mav_last_seq_ = f.seq;
      }
      if (f.msgid == kMsgHighresImu) {
        if (!mav_seq_started_) mav_seq_started_ = 1, mav_last_seq_ = f.seq, mav_sysid_ = f.sysid, mav_compid_ = f.compid;
        Result<HighresImu> m = DecodeHighresImu(f.payload);
        if (!m.ok()) continue;
        Emit(static_cast<int64_t>(m->time_usec) * 1000, Eigen::Vector3d(m->gyro[0], m->gyro[1], m->gyro[2]),
             Eigen::Vector3d(m->acc[0], m->acc[1], m->acc[2]), recv_ns, out);
      } else if (f.msgid == kMsgTimesync) {
        Result<Timesync> t = DecodeTimesync(f.payload);
        // A reply to one of our requests: tc1 is the device's time, ts1 our send time.
        if (!t.ok() || t->tc1 == 0 || t->ts1 <= 0 || t->ts1 > recv_ns) continue;
        ++stats_.timesync_replies;
        // Only round trips close to the fastest are symmetric enough for their midpoint (a reply
        // that waited in a buffer is not).
        const int64_t rtt = recv_ns - t->ts1;
        min_rtt_ns_ = std::min(min_rtt_ns_, rtt);
        if (rtt > min_rtt_ns_ + min_rtt_ns_ / 2 + 100'000) continue;
        round_trip_.AddRoundTrip(t->ts1, t->tc1, recv_ns);
      }
    }
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    for (int got = omk_decoder_feed(&omk_, data[i]); got; got = omk_decoder_next(&omk_)) {
      if (omk_.type == OMK_TYPE_TRIGGER) {
        omk_trigger t;
        if (omk_decode_trigger(omk_.payload, omk_.len, &t) != 0) continue;
        ClockFit& fit = Fit();
        std::optional<int64_t> host = fit.size() >= 2 ? fit.Map(static_cast<int64_t>(t.mcu_time_us) * 1000) : std::nullopt;
        if (!host || !triggers) {
          ++stats_.triggers_unmapped;
          continue;
        }
        ++stats_.triggers;
        triggers->push_back({*host, t.count});
        continue;
      }
      if (omk_.type != OMK_TYPE_RAW_IMU) continue;
      omk_raw_imu m;
      if (omk_decode_raw_imu(omk_.payload, omk_.len, &m) != 0) continue;
      stats_.link_frames_lost += omk_seq_update(&imu_seq_, omk_.seq);
      Emit(static_cast<int64_t>(m.mcu_time_us) * 1000,
           Eigen::Vector3d(m.gyro[0], m.gyro[1], m.gyro[2]) * static_cast<double>(m.gyro_scale),
           Eigen::Vector3d(m.accel[0], m.accel[1], m.accel[2]) * static_cast<double>(m.accel_scale), recv_ns, out);
    }
  }
  stats_.crc_errors = omk_.crc_errors;
  stats_.bytes_skipped = omk_.skipped;
}

}  // namespace omni::recorder
