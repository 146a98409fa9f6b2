#include "omni/vio/imu_preintegration.h"

#include <Eigen/Cholesky>

#include "omni/core/se3.h"

namespace omni::vio {

Preintegration::Preintegration(const ImuNoise& noise, const Eigen::Vector3d& gyro0, const Eigen::Vector3d& accel0, const Eigen::Vector3d& bg,
                               const Eigen::Vector3d& ba, bool mean_only)
    : noise_(noise), bg_(bg), ba_(ba), last_gyro_(gyro0), last_accel_(accel0), first_gyro_(gyro0), first_accel_(accel0), mean_only_(mean_only) {}

void Preintegration::Integrate(double dt, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel) {
  samples_.push_back({dt, gyro, accel});
  Step(dt, last_gyro_, last_accel_, gyro, accel);
  last_gyro_ = gyro;
  last_accel_ = accel;
}

void Preintegration::Step(double dt, const Eigen::Vector3d& g0, const Eigen::Vector3d& a0, const Eigen::Vector3d& g1,
                          const Eigen::Vector3d& a1) {
  if (dt <= 0) return;
  const Eigen::Vector3d w = 0.5 * (g0 + g1) - bg_;
  const Eigen::Quaterniond gamma_next = (gamma_ * ExpSO3(w * dt)).normalized();
  const Eigen::Matrix3d R0 = gamma_.toRotationMatrix(), R1 = gamma_next.toRotationMatrix();
  const Eigen::Vector3d f0 = a0 - ba_, f1 = a1 - ba_;
  const Eigen::Vector3d a = 0.5 * (R0 * f0 + R1 * f1);
  if (mean_only_) {
    alpha_ += beta_ * dt + 0.5 * a * dt * dt;
    beta_ += a * dt;
    gamma_ = gamma_next;
    sum_dt_ += dt;
    return;
  }
  // Error-state transition (first order, midpoint rotation for the specific force).
  const Eigen::Matrix3d Rm = 0.5 * (R0 + R1);
  const Eigen::Vector3d fm = 0.5 * (f0 + f1);
  Eigen::Matrix<double, 15, 15> F = Eigen::Matrix<double, 15, 15>::Identity();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d dtheta = ExpSO3(w * dt).toRotationMatrix().transpose();
  F.block<3, 3>(0, 3) = -0.5 * Rm * Hat(fm) * dt * dt;
  F.block<3, 3>(0, 6) = I * dt;
  F.block<3, 3>(0, 12) = -0.5 * Rm * dt * dt;
  F.block<3, 3>(3, 3) = dtheta;
  F.block<3, 3>(3, 9) = -RightJacobianSO3(w * dt) * dt;
  F.block<3, 3>(6, 3) = -Rm * Hat(fm) * dt;
  F.block<3, 3>(6, 12) = -Rm * dt;
  // Noise: white gyro / accel (discrete variance sigma^2 / dt) and bias random walks.
  Eigen::Matrix<double, 15, 12> G = Eigen::Matrix<double, 15, 12>::Zero();
  G.block<3, 3>(0, 3) = -0.5 * Rm * dt * dt;
  G.block<3, 3>(3, 0) = -RightJacobianSO3(w * dt) * dt;
  G.block<3, 3>(6, 3) = -Rm * dt;
  G.block<3, 3>(9, 6) = I * dt;
  G.block<3, 3>(12, 9) = I * dt;
  Eigen::Matrix<double, 12, 12> Q = Eigen::Matrix<double, 12, 12>::Zero();
  const double sg = noise_.gyroscope_noise_density, sa = noise_.accelerometer_noise_density;
  const double sbg = noise_.gyroscope_random_walk, sba = noise_.accelerometer_random_walk;
  Q.block<3, 3>(0, 0) = I * sg * sg / dt;
  Q.block<3, 3>(3, 3) = I * sa * sa / dt;
  Q.block<3, 3>(6, 6) = I * sbg * sbg / dt;
  Q.block<3, 3>(9, 9) = I * sba * sba / dt;
  cov_ = F * cov_ * F.transpose() + G * Q * G.transpose();
  jac_ = F * jac_;
  alpha_ += beta_ * dt + 0.5 * a * dt * dt;
  beta_ += a * dt;
  gamma_ = gamma_next;
  sum_dt_ += dt;
}

void Preintegration::Repropagate(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) {
  bg_ = bg;
  ba_ = ba;
  sum_dt_ = 0;
  alpha_.setZero();
  beta_.setZero();
  gamma_.setIdentity();
  cov_.setZero();
  jac_.setIdentity();
  Eigen::Vector3d g0 = first_gyro_, a0 = first_accel_;
  for (const ImuMeasurement& m : samples_) {
    Step(m.dt, g0, a0, m.gyro, m.accel);
    g0 = m.gyro;
    a0 = m.accel;
  }
  last_gyro_ = g0;
  last_accel_ = a0;
}

void Preintegration::Append(const Preintegration& next) {
  for (const ImuMeasurement& m : next.samples_) Integrate(m.dt, m.gyro, m.accel);
}

Preintegration::Matrix15 Preintegration::SqrtInformation() const {
  Matrix15 cov = cov_;
  cov.diagonal().array() += 1e-12;
  const Matrix15 info = cov.inverse();
  Matrix15 info_sym = 0.5 * (info + info.transpose());
  return Eigen::LLT<Matrix15>(info_sym).matrixL().transpose();
}

void Preintegration::Predict(const Eigen::Vector3d& p_i, const Eigen::Quaterniond& q_i, const Eigen::Vector3d& v_i,
                             const Eigen::Vector3d& g, Eigen::Vector3d* p_j, Eigen::Quaterniond* q_j, Eigen::Vector3d* v_j) const {
  const double T = sum_dt_;
  *p_j = p_i + v_i * T + 0.5 * g * T * T + q_i * alpha_;
  *v_j = v_i + g * T + q_i * beta_;
  *q_j = (q_i * gamma_).normalized();
}

}  // namespace omni::vio
