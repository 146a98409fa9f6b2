#include "omni/sim/trajectory.h"

#include <fmt/format.h>

#include <cmath>
#include <random>

namespace omni::sim {
namespace {

constexpr double kTwoPi = 6.283185307179586;
const Eigen::Vector3d kGravity(0, 0, -9.81);

// The integral of the quintic smoothstep x^3 (10 - 15 x + 6 x^2) (0 before 0, 1 after 1): the
// speed profile of the ramp is C2, so the warped position is C3.
double SmoothStepIntegral(double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 0.5 + (x - 1);
  return x * x * x * x * (2.5 - 3 * x + x * x);
}

}  // namespace

const char* ToString(Scenario s) {
  switch (s) {
    case Scenario::kInfinity: return "infinity";
    case Scenario::kCircle: return "circle";
    case Scenario::kRandom: return "random";
    case Scenario::kCalibration: return "calibration";
  }
  return "?";
}
Result<Scenario> ScenarioFromString(std::string_view n) {
  for (Scenario s : {Scenario::kInfinity, Scenario::kCircle, Scenario::kRandom, Scenario::kCalibration}) {
    if (n == ToString(s)) return s;
  }
  return InvalidArgumentError("unknown scenario '" + std::string(n) + "' (infinity, circle, random or calibration)");
}
const char* ToString(YawMode y) { return y == YawMode::kFixed ? "fixed" : "follow"; }
Result<YawMode> YawModeFromString(std::string_view n) {
  if (n == "fixed") return YawMode::kFixed;
  if (n == "follow") return YawMode::kFollow;
  return InvalidArgumentError("unknown yaw mode '" + std::string(n) + "' (fixed or follow)");
}

TrajectoryOptions Trajectory::WithDefaults(TrajectoryOptions o) {
  if (o.duration_s == 0) {
    o.duration_s = o.scenario == Scenario::kInfinity      ? 118.0
                   : o.scenario == Scenario::kCircle      ? 70.0
                   : o.scenario == Scenario::kCalibration ? 60.0
                                                          : 180.0;
  }
  return o;
}

Status TrajectoryOptions::Validate() const {
  if (duration_s == 0) return Status::Ok();  // Filled in by Trajectory::WithDefaults.
  if (!(duration_s > still_s + 2.0)) return InvalidArgumentError(fmt::format("duration {} s must exceed the still period by 2 s", duration_s));
  if (still_s < 0) return InvalidArgumentError("still period must be >= 0");
  if (!(max_speed_mps > 0) || !(max_accel_mps2 > 0)) return InvalidArgumentError("speed and acceleration limits must be positive");
  if (!(half_extent_x > 0.2) || !(half_extent_y > 0.2)) return InvalidArgumentError("flight region too small");
  if (!(calib_tilt_rad >= 0 && calib_tilt_rad < 1.2) || !(calib_shift_m >= 0 && calib_shift_m < 1) || !(calib_yaw_period_s > 2)) {
    return InvalidArgumentError("calibration motion: tilt in [0, 1.2) rad, shift in [0, 1) m, yaw period > 2 s");
  }
  return Status::Ok();
}

Result<Trajectory> Trajectory::Create(const TrajectoryOptions& options) {
  const TrajectoryOptions o = WithDefaults(options);
  OMNI_RETURN_IF_ERROR(o.Validate());
  Trajectory t(o);
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 4; ++k) {
    t.random_freq_(k) = (k + 1);  // Harmonics of one lap: the curve closes.
    for (int d = 0; d < 3; ++d) {
      t.random_amp_(d, k) = (0.3 + 0.7 * u(rng)) / (k + 1);
      t.random_phase_(d, k) = kTwoPi * u(rng);
    }
  }
  for (int k = 0; k < 3; ++k) t.random_yaw_[k] = (0.5 + u(rng)) * (k == 0 ? 2.0 : 1.0);
  if (o.scenario == Scenario::kCalibration) {
    t.ramp_s_ = 2.0;  // The motion's own amplitudes bound its speed (~0.3 m/s, ~1.2 rad/s).
    return t;
  }
  // Pick the curve rate so that speed and acceleration stay within the limits: measure the
  // curve's own derivative magnitudes per unit parameter and scale.
  double max_d1 = 0, max_d2 = 0;
  const double h = 1e-4;
  for (int i = 0; i < 4000; ++i) {
    const double s = i / 4000.0;
    const Eigen::Vector3d d1 = (t.Curve(s + h) - t.Curve(s - h)) / (2 * h);
    const Eigen::Vector3d d2 = (t.Curve(s + h) - 2 * t.Curve(s) + t.Curve(s - h)) / (h * h);
    max_d1 = std::max(max_d1, d1.norm());
    max_d2 = std::max(max_d2, d2.norm());
  }
  // v = rate * d1, a = rate^2 * d2 (at full speed; the ramp adds a little, hence the 0.9 margin).
  t.rate_ = 0.9 * std::min(o.max_speed_mps / max_d1, std::sqrt(o.max_accel_mps2 / max_d2));
  // The ramp's tangential acceleration (peak 1.875 v / ramp) stays below 45% of the limit, so that
  // with the curve's own (<= 81%) the total stays within it.
  t.ramp_s_ = std::max(2.0, 1.875 * t.rate_ * max_d1 / (0.45 * o.max_accel_mps2));
  t.laps_ = t.rate_ * (o.duration_s - o.still_s);
  return t;
}

Eigen::Vector3d Trajectory::Curve(double s) const {
  const double a = kTwoPi * s;
  const TrajectoryOptions& o = options_;
  switch (o.scenario) {
    case Scenario::kInfinity:  // Lemniscate of Gerono, with a gentle height change.
      return o.center + Eigen::Vector3d(o.half_extent_x * std::sin(a), o.half_extent_y * std::sin(2 * a), 0.3 * std::sin(a));
    case Scenario::kCircle: {
      const double r = std::min(o.half_extent_x, o.half_extent_y);
      return o.center + Eigen::Vector3d(r * std::cos(a) - r, r * std::sin(a), 0.2 * std::sin(2 * a));
    }
    case Scenario::kRandom: {
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      for (int k = 0; k < 4; ++k) {
        for (int d = 0; d < 3; ++d) p[d] += random_amp_(d, k) * std::sin(random_freq_(k) * a + random_phase_(d, k));
      }
      // Normalize into the flight region (amplitude sums are below 2.09 per axis).
      return o.center + Eigen::Vector3d(p.x() / 2.09 * o.half_extent_x, p.y() / 2.09 * o.half_extent_y, p.z() / 2.09 * 0.6);
    }
    case Scenario::kCalibration: return o.center;  // Position() has its own motion.
  }
  return o.center;
}

double Trajectory::Warp(double t) const {
  // Parameter s(t): 0 during the still period, then speeds up over 2 s to rate_.
  const double ramp = ramp_s_;
  const double x = (t - options_.still_s) / ramp;
  if (x <= 0) return 0;
  return rate_ * ramp * SmoothStepIntegral(x);
}

SE3 CalibrationBoardPose(const TrajectoryOptions& o, double distance_m) {
  Eigen::Matrix3d R;  // Columns: board x = world -y, board y = world z, board z = world -x.
  R << 0, 0, -1, -1, 0, 0, 0, 1, 0;
  return SE3(Eigen::Quaterniond(R), o.center + Eigen::Vector3d(distance_m, 0, 0));
}

double Trajectory::CalibrationTime(double t) const {
  const double x = (t - options_.still_s) / ramp_s_;
  return x <= 0 ? 0.0 : ramp_s_ * SmoothStepIntegral(x);
}

Eigen::Vector3d Trajectory::Position(double t) const {
  if (options_.scenario == Scenario::kCalibration) {
    const double s = CalibrationTime(t), a = options_.calib_shift_m;
    return options_.center + a * Eigen::Vector3d(std::sin(kTwoPi * s / 2.3), std::sin(kTwoPi * s / 2.9 + 2.0), std::sin(kTwoPi * s / 3.7 + 4.0));
  }
  const double s = Warp(t);
  // The curve starts at s = 0; subtract the start so the flight begins at Curve(0).
  return Curve(s);
}

Eigen::Quaterniond Trajectory::Orientation(double t) const {
  if (options_.scenario == Scenario::kCalibration) {
    // Hand-held: the rig's attitude is the motion itself (no thrust direction to follow).
    const double s = CalibrationTime(t), tilt = options_.calib_tilt_rad;
    const double yaw = kTwoPi * s / options_.calib_yaw_period_s;
    // Swings of ~3 s (peak rates ~1 rad/s, accelerations ~0.7 m/s^2): what Kalibr's guidelines ask
    // of a camera-IMU recording, slow enough for sharp images.
    const double roll = tilt * std::sin(kTwoPi * s / 3.3), pitch = tilt * std::sin(kTwoPi * s / 2.9 + 1.0);
    return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
        .normalized();
  }
  // Yaw: fixed, or along the curve's tangent (taken from the curve itself, so it is defined while
  // still); tilt: body z along the specific force a - g, as a multirotor flies.
  double yaw = 0;
  if (options_.yaw == YawMode::kFollow && options_.scenario == Scenario::kRandom) {
    // Random flights spin on their own (a smooth random yaw over the lap): the tangent of a random
    // curve can vanish where the drone hovers, and following it there would spin without bound.
    const double a = kTwoPi * Warp(t);
    yaw = random_yaw_[0] * std::sin(a) + random_yaw_[1] * std::sin(2 * a + 1.0) + random_yaw_[2] * std::sin(3 * a + 2.0);
  } else if (options_.yaw == YawMode::kFollow) {
    const double s = Warp(t), h = 1e-5;
    const Eigen::Vector3d d = Curve(s + h) - Curve(s - h);
    yaw = std::atan2(d.y(), d.x());
  }
  // A 10 ms stencil: any smooth definition of the attitude will do, and this one keeps roundoff at
  // 1e-12 m/s^2, so the attitude (and the gyro, its derivative) stays smooth to 1e-9.
  const double h = 1e-2;
  const Eigen::Vector3d acc = (Position(t + h) - 2 * Position(t) + Position(t - h)) / (h * h);
  const Eigen::Vector3d thrust = (acc - kGravity).normalized();
  const Eigen::Quaterniond tilt = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), thrust);
  return (tilt * Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))).normalized();
}

SE3 Trajectory::Pose(double t) const { return SE3(Orientation(t), Position(t)); }

KinematicState Trajectory::State(double t) const {
  KinematicState k;
  const double h = 1e-3;
  const Eigen::Vector3d p_2m = Position(t - 2 * h), p_m = Position(t - h), p0 = Position(t), p_p = Position(t + h),
                        p_2p = Position(t + 2 * h);
  k.p_world = p0;
  k.v_world = (p_2m - 8 * p_m + 8 * p_p - p_2p) / (12 * h);
  k.a_world = (-p_2m + 16 * p_m - 30 * p0 + 16 * p_p - p_2p) / (12 * h * h);
  k.q_world_body = Orientation(t);
  // omega_body = Vee(R^T dR/dt), dR/dt by the 5-point stencil on the rotation.
  const double g = 1e-4;
  const Eigen::Matrix3d R_2m = Orientation(t - 2 * g).toRotationMatrix(), R_m = Orientation(t - g).toRotationMatrix(),
                        R_p = Orientation(t + g).toRotationMatrix(), R_2p = Orientation(t + 2 * g).toRotationMatrix();
  const Eigen::Matrix3d dR = (R_2m - 8 * R_m + 8 * R_p - R_2p) / (12 * g);
  const Eigen::Matrix3d W = k.q_world_body.toRotationMatrix().transpose() * dR;
  k.omega_body = 0.5 * Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
  return k;
}

double Trajectory::Length() const {
  double len = 0;
  Eigen::Vector3d prev = Position(0);
  for (double t = 0.001; t <= options_.duration_s; t += 0.001) {
    const Eigen::Vector3d p = Position(t);
    len += (p - prev).norm();
    prev = p;
  }
  return len;
}

}  // namespace omni::sim
