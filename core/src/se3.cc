#include "omni/core/se3.h"

#include <cmath>

namespace omni {

Eigen::Matrix3d Hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

Eigen::Vector3d Vee(const Eigen::Matrix3d& M) { return {M(2, 1), M(0, 2), M(1, 0)}; }

Eigen::Quaterniond ExpSO3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  if (theta < 1e-8) {
    // Second-order: cos(t/2) ~ 1 - t^2/8, sin(t/2)/t ~ 1/2 - t^2/48.
    const double t2 = theta * theta;
    const Eigen::Vector3d v = phi * (0.5 - t2 / 48.0);
    return Eigen::Quaterniond(1.0 - t2 / 8.0, v.x(), v.y(), v.z()).normalized();
  }
  const Eigen::Vector3d v = phi * (std::sin(0.5 * theta) / theta);
  return Eigen::Quaterniond(std::cos(0.5 * theta), v.x(), v.y(), v.z());
}

Eigen::Vector3d LogSO3(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // The shorter of the two equivalent rotations.
  const Eigen::Vector3d v = q.vec();
  const double sin_half = v.norm();
  if (sin_half < 1e-10) {
    // theta ~ 2 sin_half / w for small angles.
    return v * (2.0 / q.w());
  }
  const double theta = 2.0 * std::atan2(sin_half, q.w());
  return v * (theta / sin_half);
}

Eigen::Matrix3d RightJacobianSO3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d W = Hat(phi);
  if (theta < 1e-5) return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 6.0;
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(theta)) / t2 * W +
         (theta - std::sin(theta)) / (t2 * theta) * W * W;
}

Eigen::Matrix3d RightJacobianInverseSO3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d W = Hat(phi);
  if (theta < 1e-5) return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 12.0;
  const double c = 1.0 / (theta * theta) - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Eigen::Matrix3d::Identity() + 0.5 * W + c * W * W;
}

Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& phi) { return RightJacobianSO3(-phi); }

Result<SE3> SE3::FromMatrix(const Eigen::Matrix4d& T, double tol) {
  if ((T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > tol) {
    return InvalidArgumentError("last row of the 4x4 transform is not [0, 0, 0, 1]");
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double orth_err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orth_err > tol) {
    return InvalidArgumentError("rotation block is not orthonormal (max |R^T R - I| = " +
                                std::to_string(orth_err) + ")");
  }
  if (std::abs(R.determinant() - 1.0) > tol) {
    return InvalidArgumentError("rotation block has determinant " + std::to_string(R.determinant()) +
                                ", not +1 (a reflection?)");
  }
  return SE3(R, T.topRightCorner<3, 1>());
}

SE3 SE3::Exp(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>();
  const Eigen::Vector3d phi = xi.tail<3>();
  return SE3(ExpSO3(phi), LeftJacobianSO3(phi) * rho);
}

Vector6d SE3::Log() const {
  const Eigen::Vector3d phi = LogSO3(q_);
  Vector6d xi;
  // Jl(phi)^-1 = Jr(-phi)^-1.
  xi.head<3>() = RightJacobianInverseSO3(-phi) * t_;
  xi.tail<3>() = phi;
  return xi;
}

Eigen::Matrix4d SE3::Matrix() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = rotation();
  T.topRightCorner<3, 1>() = t_;
  return T;
}

SE3 SE3::Inverse() const {
  const Eigen::Quaterniond qi = q_.conjugate();
  return SE3(qi, -(qi * t_));
}

SE3 SE3::operator*(const SE3& other) const { return SE3(q_ * other.q_, q_ * other.t_ + t_); }

Eigen::Matrix<double, 3, 6> SE3::JacobianActionRightPerturbation(const Eigen::Vector3d& p) const {
  Eigen::Matrix<double, 3, 6> J;
  const Eigen::Matrix3d R = rotation();
  J.leftCols<3>() = R;
  J.rightCols<3>() = -R * Hat(p);
  return J;
}

SE3 Interpolate(const SE3& a, const SE3& b, double s) {
  return a * SE3::Exp(s * (a.Inverse() * b).Log());
}

Eigen::Quaterniond InterpolateSO3(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double s) {
  return a * ExpSO3(s * LogSO3(a.conjugate() * b));
}

}  // namespace omni
