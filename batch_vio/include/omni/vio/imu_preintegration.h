#pragma once
// IMU preintegration between two keyframes (midpoint integration on SO(3)), with the covariance
// of the preintegrated terms from the Kalibr noise densities and the first-order Jacobians with
// respect to the bias linearization point (Forster et al. / VINS-Mono formulation).
//
// Error state order (rows of the covariance and of the residual): delta position (alpha, 3),
// delta rotation (theta, 3), delta velocity (beta, 3), gyro bias (3), accelerometer bias (3).
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "omni/core/rig.h"

namespace omni::vio {

struct ImuMeasurement {
  double dt = 0;                                     // Seconds to the next measurement.
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();    // rad/s.
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();   // m/s^2.
};

class Preintegration {
 public:
  using Matrix15 = Eigen::Matrix<double, 15, 15>;
  // `mean_only`: the preintegrated mean alone (a frame's prediction), no covariance or bias
  // Jacobians (a factor needs them); its alpha/beta/gamma equal the full integration's exactly.
  Preintegration(const ImuNoise& noise, const Eigen::Vector3d& gyro0, const Eigen::Vector3d& accel0, const Eigen::Vector3d& bg,
                 const Eigen::Vector3d& ba, bool mean_only = false);
  // Integrates to a new sample `dt` seconds after the previous one.
  void Integrate(double dt, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel);
  // Re-integrates every stored sample about new biases (when the estimate moved far).
  void Repropagate(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba);
  // Appends another preintegration that starts where this one ends (same biases assumed).
  void Append(const Preintegration& next);

  double sum_dt() const { return sum_dt_; }
  const Eigen::Vector3d& alpha() const { return alpha_; }
  const Eigen::Quaterniond& gamma() const { return gamma_; }
  const Eigen::Vector3d& beta() const { return beta_; }
  const Eigen::Vector3d& bg() const { return bg_; }
  const Eigen::Vector3d& ba() const { return ba_; }
  const Matrix15& covariance() const { return cov_; }
  const Matrix15& jacobian() const { return jac_; }  // d(error state) / d(error state at start).
  // Upper-triangular square root of the information (r_weighted = sqrt_info * r).
  Matrix15 SqrtInformation() const;

  // The preintegrated state j predicted from state i (for propagation and tests).
  void Predict(const Eigen::Vector3d& p_i, const Eigen::Quaterniond& q_i, const Eigen::Vector3d& v_i, const Eigen::Vector3d& gravity,
               Eigen::Vector3d* p_j, Eigen::Quaterniond* q_j, Eigen::Vector3d* v_j) const;

 private:
  void Step(double dt, const Eigen::Vector3d& g0, const Eigen::Vector3d& a0, const Eigen::Vector3d& g1, const Eigen::Vector3d& a1);
  ImuNoise noise_;
  Eigen::Vector3d bg_, ba_;
  Eigen::Vector3d last_gyro_, last_accel_, first_gyro_, first_accel_;
  double sum_dt_ = 0;
  Eigen::Vector3d alpha_ = Eigen::Vector3d::Zero(), beta_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond gamma_ = Eigen::Quaterniond::Identity();
  Matrix15 cov_ = Matrix15::Zero(), jac_ = Matrix15::Identity();
  std::vector<ImuMeasurement> samples_;  // dt to each sample and the sample.
  bool mean_only_ = false;
};

}  // namespace omni::vio
