#pragma once
// Pose blocks for Ceres problems, shared by the modules that link Ceres (vio, calibration); core
// itself does not link Ceres, so only include this where Ceres is a dependency.
//
// Layout: pose[7] = translation (3), quaternion (x, y, z, w: Eigen's memory order), with
// PoseManifold (EigenQuaternionManifold on the rotation: R' = Exp(2 delta) R, perturbed on the left).
#include <ceres/ceres.h>

#include <Eigen/Core>

namespace omni {

using PoseManifold = ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::EigenQuaternionManifold>;

// Ambient Jacobian (rows x 4) of a quaternion block from the Jacobian with respect to a rotation
// vector applied on the left, R' = Exp(theta) R (rows x 3). Ceres' EigenQuaternionManifold
// tangent delta is half of theta (Plus = [cos|delta|, sin|delta| delta/|delta|] * q), so
// J_delta = 2 J_theta; its PlusJacobian P has orthonormal columns for a unit quaternion, so
// J_q = J_delta P^T gives back J_delta = J_q P in Ceres exactly.
template <int Rows>
Eigen::Matrix<double, Rows, 4> QuaternionAmbientJacobian(const double* q, const Eigen::Matrix<double, Rows, 3>& J_theta) {
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> P;
  ceres::EigenQuaternionManifold().PlusJacobian(q, P.data());
  return (2.0 * J_theta) * P.transpose();
}

}  // namespace omni
