#pragma once
// Smooth synthetic flight trajectories with exact kinematics: infinity (figure eight), circle and
// random, yaw fixed or following the direction of travel; and `calibration`, a hand-held-like
// motion in front of a target at +x of the centre (a slow yaw sweep that brings the target into
// every camera and every adjacent pair's overlap, with roll, pitch and small translations that
// excite every axis), a still period at the start, speed and
// acceleration limits. Positions are analytic (C-infinity curves under a C3 time warp); the
// derivatives the IMU needs come from 5-point central differences of the analytic functions
// (error ~1e-10 m/s^2), so the IMU is the trajectory's derivative to well below sensor noise.

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <string_view>

#include "omni/core/se3.h"
#include "omni/core/status.h"

namespace omni::sim {

enum class Scenario { kInfinity, kCircle, kRandom, kCalibration };
enum class YawMode { kFixed, kFollow };
const char* ToString(Scenario s);
Result<Scenario> ScenarioFromString(std::string_view name);
const char* ToString(YawMode y);
Result<YawMode> YawModeFromString(std::string_view name);

struct TrajectoryOptions {
  Scenario scenario = Scenario::kInfinity;
  YawMode yaw = YawMode::kFixed;
  double duration_s = 0.0;        // Total, including the still period; 0: the scenario's default
                                  // (infinity 118 s ~70 m, circle 70 s ~58 m, random 180 s ~60 m,
                                  // calibration 60 s: three yaw turns).
  double still_s = 2.0;           // Hover at the start (IMU initialization from rest).
  double max_speed_mps = 1.0;     // The path is slowed until these limits hold.
  double max_accel_mps2 = 0.6;
  Eigen::Vector3d center = Eigen::Vector3d(0, 0, 1.5);  // Arena frame, metres.
  double half_extent_x = 4.0;     // Horizontal half sizes of the flown region (the 10 x 8 m arena
  double half_extent_y = 2.8;     // keeps 1 m to the walls).
  uint64_t seed = 1;              // For kRandom.
  // kCalibration: the amplitudes of the hand-held motion.
  double calib_tilt_rad = 0.45;       // Roll and pitch swing.
  double calib_shift_m = 0.1;         // Translation swing per axis.
  double calib_yaw_period_s = 20.0;   // One full yaw turn.
  Status Validate() const;
};

struct KinematicState {
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();    // Body (IMU) position.
  Eigen::Vector3d v_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d a_world = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_world_body = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_body = Eigen::Vector3d::Zero();  // rad/s, body frame.
  SE3 T_world_body() const { return SE3(q_world_body, p_world); }
};

// Where the calibration scenario's target stands: its centre `distance_m` in front (+x) of the
// trajectory's centre, facing it (board frame: x right and y up as seen from the rig, z towards it).
SE3 CalibrationBoardPose(const TrajectoryOptions& options, double distance_m);

class Trajectory {
 public:
  static Result<Trajectory> Create(const TrajectoryOptions& options);
  // Position and orientation at t (seconds from the start).
  SE3 Pose(double t) const;
  // Pose plus velocity, acceleration and body angular velocity.
  KinematicState State(double t) const;
  double duration() const { return options_.duration_s; }
  // Path length (numerically, 1 ms steps).
  double Length() const;
  const TrajectoryOptions& options() const { return options_; }
  // The options with defaults filled in (the scenario's duration).
  static TrajectoryOptions WithDefaults(TrajectoryOptions o);

 private:
  explicit Trajectory(const TrajectoryOptions& o) : options_(o) {}
  Eigen::Vector3d Curve(double s) const;   // The shape, parameter s in [0, 1) per lap.
  double Warp(double t) const;             // Time warp: still, then a smooth ramp to full speed.
  double ramp_s_ = 2.0;                    // Duration of the ramp.
  Eigen::Vector3d Position(double t) const;
  double CalibrationTime(double t) const;  // kCalibration: seconds of full motion (smooth start).
  Eigen::Quaterniond Orientation(double t) const;

  TrajectoryOptions options_;
  double laps_ = 1.0;         // Laps of the curve over the flight.
  double rate_ = 0.0;         // Curve parameter per second at full speed.
  Eigen::Matrix<double, 3, 4> random_amp_;    // kRandom: sums of sinusoids.
  Eigen::Matrix<double, 3, 4> random_phase_;
  Eigen::Matrix<double, 1, 4> random_freq_;
  Eigen::Vector3d random_yaw_;                 // kRandom: amplitudes of the spinning yaw.
};

}  // namespace omni::sim
