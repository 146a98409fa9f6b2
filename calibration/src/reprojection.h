#pragma once
// Reprojection residuals shared by the calibration stages (internal): camera models dispatched to
// their camera_math structs, and Ceres costs of a target corner with analytic Jacobians (poses
// laid out as core/ceres_pose.h says: t, then q; rotations perturbed on the left).
#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "omni/core/camera.h"
#include "omni/core/ceres_pose.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"

#include <array>

namespace omni::calibration::internal {

using camera_math::DomainLimits;

inline Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// Calls f with the camera_math struct of a model type (a value of it, for its type).
template <typename F>
Status WithMath(CameraModelType type, F&& f) {
  switch (type) {
    case CameraModelType::kPinholeRadtan: return f(camera_math::PinholeRadtanMath{});
    case CameraModelType::kPinholeEquidistant: return f(camera_math::EquidistantMath{});
    case CameraModelType::kMeiRadtan: return f(camera_math::MeiRadtanMath{});
    case CameraModelType::kDoubleSphere: return f(camera_math::DoubleSphereMath{});
    case CameraModelType::kExtendedUnified: return f(camera_math::EucmMath{});
    case CameraModelType::kCylindrical: break;
  }
  return UnimplementedError(fmt::format("intrinsic calibration of the {} model is not supported", ToString(type)));
}

// Projection without Jacobians.
template <typename Math>
bool ProjectOnly(const double* k, const Eigen::Vector3d& p, Eigen::Vector2d* uv) {
  return Math::Project(k, DomainLimits{}, p, uv, static_cast<Eigen::Matrix<double, 2, 3>*>(nullptr),
                       static_cast<Eigen::Matrix<double, 2, Math::kNumParams>*>(nullptr));
}

// Whether p projects and stays projectable when its direction turns by `margin_rad` any way (a
// residual near the edge of a model's domain makes the solver's steps fail to evaluate).
template <typename Math>
bool ProjectsWithMargin(const double* k, const Eigen::Vector3d& p, double margin_rad) {
  Eigen::Vector2d uv;
  if (!ProjectOnly<Math>(k, p, &uv)) return false;
  const Eigen::Vector3d a = p.unitOrthogonal(), b = p.normalized().cross(a);
  for (const Eigen::Vector3d& axis : {a, Eigen::Vector3d(-a), b, Eigen::Vector3d(-b)}) {
    if (!ProjectOnly<Math>(k, Eigen::AngleAxisd(margin_rad, axis) * p, &uv)) return false;
  }
  return true;
}

// The residual project(p_cam) - uv_seen into `residuals`; with `jacobians`, the intrinsics block
// (jacobians[0], when asked for) and *J_p = d(uv)/d(p_cam) for the caller's pose blocks.
template <typename Math>
bool ProjectResidual(const double* k, const Eigen::Vector3d& p_cam, const Eigen::Vector2d& uv_seen, double* residuals, double** jacobians,
                     Eigen::Matrix<double, 2, 3>* J_p) {
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, Math::kNumParams> J_k;
  const bool want = jacobians != nullptr;
  if (!Math::Project(k, DomainLimits{}, p_cam, &uv, want ? J_p : nullptr, want && jacobians[0] ? &J_k : static_cast<decltype(&J_k)>(nullptr))) {
    return false;
  }
  Eigen::Map<Eigen::Vector2d> r(residuals);
  r = uv - uv_seen;
  if (want && jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, 2, Math::kNumParams, Eigen::RowMajor>> Jk(jacobians[0]);
    Jk = J_k;
  }
  return true;
}

// A target corner seen at `uv`: r = project(R p + t) - uv, pixels; blocks: intrinsics, T_cam_target.
template <typename Math>
class CornerCost : public ceres::SizedCostFunction<2, Math::kNumParams, 7> {
 public:
  CornerCost(const Eigen::Vector3d& p_target, const Eigen::Vector2d& uv) : p_(p_target), uv_(uv) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const double* k = params[0];
    const double* pose = params[1];
    const Eigen::Map<const Eigen::Vector3d> t(pose);
    const Eigen::Map<const Eigen::Quaterniond> q(pose + 3);
    const Eigen::Vector3d Rp = q * p_;
    const Eigen::Vector3d p_cam = Rp + t;
    Eigen::Matrix<double, 2, 3> J_p;
    if (!ProjectResidual<Math>(k, p_cam, uv_, residuals, jacobians, &J_p)) return false;
    if (!jacobians) return true;
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[1]);
      J.leftCols<3>() = J_p;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(pose + 3, Eigen::Matrix<double, 2, 3>(-J_p * Skew(Rp)));
    }
    return true;
  }

 private:
  Eigen::Vector3d p_;
  Eigen::Vector2d uv_;
};

// A target corner seen by camera i of a rig: r = project(T_ci_c0 T_c0_target p) - uv; blocks:
// intrinsics, T_ci_c0, T_c0_target.
template <typename Math>
class RigCornerCost : public ceres::SizedCostFunction<2, Math::kNumParams, 7, 7> {
 public:
  RigCornerCost(const Eigen::Vector3d& p_target, const Eigen::Vector2d& uv) : p_(p_target), uv_(uv) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const double* k = params[0];
    const Eigen::Map<const Eigen::Vector3d> ta(params[1]), tb(params[2]);
    const Eigen::Map<const Eigen::Quaterniond> qa(params[1] + 3), qb(params[2] + 3);
    const Eigen::Vector3d Rb_p = qb * p_;
    const Eigen::Vector3d q0 = Rb_p + tb;  // In camera 0.
    const Eigen::Matrix3d Ra = qa.toRotationMatrix();
    const Eigen::Vector3d Ra_q0 = Ra * q0;
    const Eigen::Vector3d p_cam = Ra_q0 + ta;
    Eigen::Matrix<double, 2, 3> J_p;
    if (!ProjectResidual<Math>(k, p_cam, uv_, residuals, jacobians, &J_p)) return false;
    if (!jacobians) return true;
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[1]);
      J.leftCols<3>() = J_p;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(params[1] + 3, Eigen::Matrix<double, 2, 3>(-J_p * Skew(Ra_q0)));
    }
    if (jacobians[2]) {
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[2]);
      const Eigen::Matrix<double, 2, 3> J_q0 = J_p * Ra;
      J.leftCols<3>() = J_q0;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(params[2] + 3, Eigen::Matrix<double, 2, 3>(-J_q0 * Skew(Rb_p)));
    }
    return true;
  }

 private:
  Eigen::Vector3d p_;
  Eigen::Vector2d uv_;
};

// A pose as a Ceres block (t, q) and back.
inline std::array<double, 7> ToBlock(const SE3& T) {
  const Eigen::Quaterniond& q = T.so3();
  return {T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w()};
}
inline SE3 FromBlock(const double* b) {
  return SE3(Eigen::Quaterniond(b[6], b[3], b[4], b[5]).normalized(), Eigen::Vector3d(b[0], b[1], b[2]));
}

}  // namespace omni::calibration::internal
