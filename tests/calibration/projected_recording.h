#pragma once
// Target recordings without rendering, for the calibration tests: the calibration scenario's
// motion, the target's corners projected into every camera of a rig with Gaussian noise.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "omni/calibration/detections.h"
#include "omni/calibration/target.h"
#include "omni/core/rig.h"
#include "omni/formats/log.h"
#include "omni/sim/trajectory.h"

namespace omni::testing {

// The rotation angle of an error pose, degrees.
inline double RotationDeg(const SE3& err) { return 2 * std::asin(std::min(1.0, err.so3().vec().norm())) * 180 / M_PI; }

// A rig's true cameras and their poses in cam0 (what the intrinsics and extrinsics stages should
// give): for the stages tested on their own.
struct TrueCameras {
  std::vector<const CameraModel*> models;
  std::vector<SE3> T_cam_cam0;
};
inline TrueCameras TrueCamerasOf(const Rig& rig) {
  TrueCameras t;
  for (const RigCamera& c : rig.cameras) {
    t.models.push_back(c.model.get());
    t.T_cam_cam0.push_back(*c.T_cam_imu * rig.cameras[0].T_cam_imu->Inverse());
  }
  return t;
}

// A target pose in front of the camera: its centre 0.45-0.9 m away along a direction up to
// `max_off_axis` rad from the optical axis, facing the camera within +-0.6 rad.
inline SE3 RandomPose(const calibration::CalibrationTarget& t, std::mt19937_64& rng, double max_off_axis) {
  std::uniform_real_distribution<double> u(-1, 1), d(0.45, 0.9);
  // Off-axis angles spread so that the outer field of view gets as many views as the centre.
  const double off = max_off_axis * std::sqrt(0.5 * (1 + u(rng))), azimuth = M_PI * u(rng);
  const Eigen::Vector3d dir(std::sin(off) * std::cos(azimuth), std::sin(off) * std::sin(azimuth), std::cos(off));
  // Facing the camera: target z towards it, then a random tilt and roll.
  const Eigen::Vector3d z = -dir;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized() * -1.0;
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  R = R * (Eigen::AngleAxisd(0.6 * u(rng), Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(0.6 * u(rng), Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(M_PI * u(rng), Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
  return SE3(Eigen::Quaterniond(R), d(rng) * dir - R * t.Center());
}

// Detections of the calibration scenario's motion, projected (no rendering): every camera's view of
// the target in every frame set, with Gaussian corner noise.
// With `imu`, also the IMU's samples at the rig's IMU rate (its noise model, exact otherwise) and
// the cameras' views taken `time_offset_s` later than their stamps (Kalibr's timeshift_cam_imu).
inline calibration::RecordingDetections ProjectedRecording(const Rig& rig, const calibration::CalibrationTarget& t, double duration_s, double sigma,
                                                           uint64_t seed, std::vector<formats::ImuSample>* imu = nullptr, double time_offset_s = 0.0) {
  using namespace calibration;
  sim::TrajectoryOptions to;
  to.scenario = sim::Scenario::kCalibration;
  to.duration_s = duration_s;
  Result<sim::Trajectory> traj = sim::Trajectory::Create(to);
  EXPECT_TRUE(traj.ok());
  const SE3 T_world_target = sim::CalibrationBoardPose(to, 0.87 * t.Extent().maxCoeff()) * SE3(Eigen::Quaterniond::Identity(), -t.Center());
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, sigma);
  RecordingDetections d;
  for (int c = 0; c < rig.num_cameras(); ++c) {
    d.cameras.push_back(c);
    d.widths.push_back(rig.cameras[c].model->width());
    d.heights.push_back(rig.cameras[c].model->height());
  }
  d.views.resize(rig.num_cameras());
  for (double time = 0; time < duration_s; time += 0.05) {
    d.t_ns.push_back(static_cast<int64_t>(std::llround(time * 1e9)));
    const SE3 T_world_imu = traj->Pose(std::clamp(time + time_offset_s, 0.0, duration_s));
    for (int c = 0; c < rig.num_cameras(); ++c) {
      const CameraModel& m = *rig.cameras[c].model;
      const SE3 T_cam_target = *rig.cameras[c].T_cam_imu * T_world_imu.Inverse() * T_world_target;
      TargetObservation o;
      for (int id = 0; id < t.NumPoints(); ++id) {
        const Eigen::Vector3d p = T_cam_target * t.Point(id);
        // Seen from the front only (the target's z towards the camera).
        const Eigen::Vector3d normal = T_cam_target.rotation().col(2);
        Eigen::Vector2d uv;
        if (normal.dot(-p) <= 0.2 * p.norm() || !m.Project(p, &uv) || !m.InImage(uv, 5)) continue;
        o.ids.push_back(id);
        o.corners.push_back(uv + Eigen::Vector2d(n(rng), n(rng)));
      }
      if (o.ids.size() < 16) o = TargetObservation();
      o.tags = static_cast<int>(o.ids.size() / 4);
      d.views[c].push_back(o);
    }
  }
  if (imu) {
    const double rate = rig.imu ? rig.imu->update_rate_hz : 200.0;
    std::normal_distribution<double> unit(0, 1);
    const double sg = rig.imu ? rig.imu->gyroscope_noise_density * std::sqrt(rate) : 0,
                 sa = rig.imu ? rig.imu->accelerometer_noise_density * std::sqrt(rate) : 0;
    for (double time = 0; time < duration_s; time += 1.0 / rate) {
      const sim::KinematicState k = traj->State(time);
      formats::ImuSample s;
      s.t_ns = static_cast<int64_t>(std::llround(time * 1e9));
      s.gyro = k.omega_body + sg * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
      s.accel = k.q_world_body.conjugate() * (k.a_world - Eigen::Vector3d(0, 0, -9.81)) + sa * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
      imu->push_back(s);
    }
  }
  return d;
}

}  // namespace omni::testing
