// OdometrySink: the estimate out to the flight controller as MAVLink ODOMETRY, and its TIMESYNC.
#include "stages.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"

namespace omni::live::internal {

using recorder::HostNowNs;

// --- OdometrySink ---

// ODOMETRY from a VIO state. OmniKit's world is gravity-aligned z-up and the IMU frame is taken as
// the vehicle body (FLU); MAVLink wants LOCAL_FRD / BODY_FRD: both turn by 180 deg about x.
// time_usec is the data's clock (the host's with capture); PX4 maps it with TIMESYNC, which
// the MavlinkLink answers on the same clock.
recorder::Odometry ToOdometry(const vio::NavState& s, const LiveOptions& o, uint8_t reset_counter) {
  const Eigen::Matrix3d F = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Matrix3d R = F * s.T_world_imu.rotation() * F;
  const Eigen::Vector3d p = F * s.T_world_imu.translation();
  const Eigen::Vector3d v = F * (s.T_world_imu.rotation().transpose() * s.v_world);
  const Eigen::Vector3d w = F * s.omega;
  const Eigen::Quaterniond q(R);
  recorder::Odometry m;
  m.time_usec = static_cast<uint64_t>(std::max<int64_t>(0, s.t_ns / 1000));
  m.x = static_cast<float>(p.x()), m.y = static_cast<float>(p.y()), m.z = static_cast<float>(p.z());
  m.q[0] = static_cast<float>(q.w()), m.q[1] = static_cast<float>(q.x()), m.q[2] = static_cast<float>(q.y()), m.q[3] = static_cast<float>(q.z());
  m.vx = static_cast<float>(v.x()), m.vy = static_cast<float>(v.y()), m.vz = static_cast<float>(v.z());
  m.rollspeed = static_cast<float>(w.x()), m.pitchspeed = static_cast<float>(w.y()), m.yawspeed = static_cast<float>(w.z());
  // Covariances (row-major upper triangles of 6x6): pose (x y z, roll pitch yaw) in LOCAL_FRD,
  // velocity and rates in BODY_FRD. The estimator's when it has one (its attitude perturbation
  // is world-side, so in FRD it is F d too), else the configured deviations.
  Eigen::Matrix<double, 6, 6> pose_cov = Eigen::Matrix<double, 6, 6>::Zero(), vel_cov = Eigen::Matrix<double, 6, 6>::Zero();
  pose_cov.diagonal() << Eigen::Vector3d::Constant(o.position_std_m * o.position_std_m), Eigen::Vector3d::Constant(o.angle_std_rad * o.angle_std_rad);
  vel_cov.diagonal() << Eigen::Vector3d::Constant(o.velocity_std_m_s * o.velocity_std_m_s), Eigen::Vector3d::Constant(o.angle_std_rad * o.angle_std_rad);
  if (s.has_covariance) {
    Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
    G.topLeftCorner<3, 3>() = F, G.bottomRightCorner<3, 3>() = F;
    pose_cov = G * s.covariance.topLeftCorner<6, 6>() * G.transpose();
    const Eigen::Matrix3d Rb = F * s.T_world_imu.rotation().transpose();  // World velocity -> BODY_FRD.
    vel_cov.topLeftCorner<3, 3>() = Rb * s.covariance.bottomRightCorner<3, 3>() * Rb.transpose();
  }
  for (int i = 0, k = 0; i < 6; ++i) {
    for (int j = i; j < 6; ++j, ++k) {
      m.pose_covariance[k] = static_cast<float>(pose_cov(i, j));
      m.velocity_covariance[k] = static_cast<float>(vel_cov(i, j));
    }
  }
  m.reset_counter = reset_counter;
  return m;
}

Result<std::unique_ptr<OdometrySink>> OdometrySink::Open(const LiveOptions& o) {
  std::unique_ptr<OdometrySink> s(new OdometrySink(o));
  if (!o.mavlink.empty()) {
    OMNI_ASSIGN_OR_RETURN(s->link_, recorder::MavlinkLink::Open(o.mavlink));
  }
  return s;
}

void OdometrySink::Send(const vio::NavState& s) {
  if (!link_) return;
  const auto frame = recorder::EncodeMavlink2(recorder::kMsgOdometry, recorder::EncodeOdometry(ToOdometry(s, o_, reset_counter_)), seq_++, o_.sysid, o_.compid);
  if (link_->Send(frame).ok())
    sent_.fetch_add(1, std::memory_order_relaxed);
  else
    errors_.fetch_add(1, std::memory_order_relaxed);
}

void OdometrySink::StartTimesync(std::function<int64_t()> data_clock) {
  if (link_) link_->StartTimesyncResponder(std::move(data_clock), o_.sysid, o_.compid);
}

uint64_t OdometrySink::StopTimesync() {
  if (!link_) return 0;
  link_->StopResponder();
  return link_->timesync_replies;
}

}  // namespace omni::live::internal
