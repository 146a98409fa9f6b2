#pragma once
// SO(3) and SE(3) on Eigen, in the conventions of the rest of OmniKit:
// - T_a_b maps points from frame b to frame a: p_a = T_a_b * p_b.
// - Tangent vectors of SE(3) are 6-vectors xi = [rho; phi] (translation part first, as in
//   Sophus), phi an axis-angle vector in radians.
// - Perturbations are on the right: T * Exp(delta). Jacobians named J_<output>_<input>.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "omni/core/status.h"

namespace omni {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// [v]x, the 3x3 skew-symmetric matrix with [v]x w = v x w.
Eigen::Matrix3d Hat(const Eigen::Vector3d& v);
// The inverse of Hat (reads the three off-diagonal entries; M is assumed skew-symmetric).
Eigen::Vector3d Vee(const Eigen::Matrix3d& M);

// Rodrigues' formula; exact for all angles, Taylor-expanded below 1e-8 rad.
Eigen::Quaterniond ExpSO3(const Eigen::Vector3d& phi);
// The axis-angle vector of q, with angle in [0, pi]. q must be a unit quaternion.
Eigen::Vector3d LogSO3(const Eigen::Quaterniond& q);

// Right Jacobian of SO(3): Exp(phi + d) ~= Exp(phi) Exp(Jr(phi) d) for small d.
Eigen::Matrix3d RightJacobianSO3(const Eigen::Vector3d& phi);
// Its inverse: Log(Exp(phi) Exp(d)) ~= phi + Jr^-1(phi) d. Valid for |phi| < 2 pi.
Eigen::Matrix3d RightJacobianInverseSO3(const Eigen::Vector3d& phi);
// Left Jacobian: Exp(phi + d) ~= Exp(Jl(phi) d) Exp(phi); Jl(phi) = Jr(-phi).
Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& phi);

// A rigid transform. Invariant: the quaternion is unit norm (within 1e-9); every constructor and
// operation renormalizes.
class SE3 {
 public:
  SE3() : q_(Eigen::Quaterniond::Identity()), t_(Eigen::Vector3d::Zero()) {}
  SE3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : q_(q.normalized()), t_(t) {}
  SE3(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) : q_(Eigen::Quaterniond(R).normalized()), t_(t) {}

  static SE3 Identity() { return SE3(); }
  // From a 4x4 homogeneous matrix. Fails when the last row is not [0 0 0 1] or the rotation block
  // is not orthonormal with determinant +1 (tolerance `tol` on |R^T R - I| and |det R - 1|).
  static Result<SE3> FromMatrix(const Eigen::Matrix4d& T, double tol = 1e-6);

  // Group exponential of xi = [rho; phi].
  static SE3 Exp(const Vector6d& xi);
  // Its inverse: xi = [rho; phi] with |phi| <= pi.
  Vector6d Log() const;

  const Eigen::Quaterniond& so3() const { return q_; }
  Eigen::Matrix3d rotation() const { return q_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return t_; }
  Eigen::Matrix4d Matrix() const;

  SE3 Inverse() const;
  SE3 operator*(const SE3& other) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return q_ * p + t_; }

  // d(T Exp(delta) p)/d(delta) at delta = 0, a 3x6 matrix: [R, -R [p]x].
  Eigen::Matrix<double, 3, 6> JacobianActionRightPerturbation(const Eigen::Vector3d& p) const;

 private:
  Eigen::Quaterniond q_;
  Eigen::Vector3d t_;
};

// Geodesic interpolation: a * Exp(s * Log(a^-1 b)); s = 0 gives a, s = 1 gives b.
SE3 Interpolate(const SE3& a, const SE3& b, double s);

// Rotation-only interpolation (slerp along the shortest arc), s in [0, 1].
Eigen::Quaterniond InterpolateSO3(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double s);

}  // namespace omni
