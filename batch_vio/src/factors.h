#pragma once
// Ceres residuals of the sliding window (internal). Parameter layouts:
//   pose[7] = p_world_imu (3), q_world_imu (x, y, z, w: Eigen's memory order, EigenQuaternionManifold)
//   speed_bias[9] = v_world (3), gyro bias (3), accelerometer bias (3)
//   inv_depth[1] = 1 / distance along the anchor bearing, 1/m.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "omni/core/se3.h"
#include "omni/vio/imu_preintegration.h"

namespace omni::vio::internal {

template <typename T>
Eigen::Matrix<T, 3, 1> QuatVec(const Eigen::Quaternion<T>& q) {
  return q.vec();
}

// 15-dim IMU residual between keyframes i and j, weighted by the preintegration's information.
struct ImuFactor {
  ImuFactor(const Preintegration* pre, const Eigen::Vector3d& gravity) : pre_(pre), g_(gravity), sqrt_info_(pre->SqrtInformation()) {}

  template <typename T>
  bool operator()(const T* pose_i, const T* sb_i, const T* pose_j, const T* sb_j, T* residual) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_i(pose_i), p_j(pose_j), v_i(sb_i), bg_i(sb_i + 3), ba_i(sb_i + 6), v_j(sb_j), bg_j(sb_j + 3), ba_j(sb_j + 6);
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(pose_i + 3), q_j(pose_j + 3);
    const double dt = pre_->sum_dt();
    const Eigen::Matrix<double, 15, 15>& J = pre_->jacobian();
    const V3 dbg = bg_i - pre_->bg().cast<T>(), dba = ba_i - pre_->ba().cast<T>();
    const V3 alpha = pre_->alpha().cast<T>() + J.block<3, 3>(0, 9).cast<T>() * dbg + J.block<3, 3>(0, 12).cast<T>() * dba;
    const V3 beta = pre_->beta().cast<T>() + J.block<3, 3>(6, 9).cast<T>() * dbg + J.block<3, 3>(6, 12).cast<T>() * dba;
    const V3 dtheta = J.block<3, 3>(3, 9).cast<T>() * dbg;
    // Small-angle correction of the preintegrated rotation: gamma * Exp(dtheta).
    const Eigen::Quaternion<T> corr(T(1), dtheta.x() / T(2), dtheta.y() / T(2), dtheta.z() / T(2));
    const Eigen::Quaternion<T> gamma = pre_->gamma().cast<T>() * corr;
    const Eigen::Quaternion<T> q_i_inv = q_i.conjugate();
    const V3 g = g_.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 15, 1>> r(residual);
    r.template segment<3>(0) = q_i_inv * (p_j - p_i - v_i * T(dt) - T(0.5 * dt * dt) * g) - alpha;
    const Eigen::Quaternion<T> dq = gamma.conjugate() * (q_i_inv * q_j);
    const V3 dq_vec = dq.vec();
    r.template segment<3>(3) = (dq.w() < T(0) ? T(-2) : T(2)) * dq_vec;
    r.template segment<3>(6) = q_i_inv * (v_j - v_i - g * T(dt)) - beta;
    r.template segment<3>(9) = bg_j - bg_i;
    r.template segment<3>(12) = ba_j - ba_i;
    r = sqrt_info_.cast<T>() * r;
    return true;
  }

  const Preintegration* pre_;
  Eigen::Vector3d g_;
  Eigen::Matrix<double, 15, 15> sqrt_info_;
};

// A landmark seen along unit bearing b_a in camera ca of its anchor keyframe, at inverse depth
// rho, observed along unit bearing b_o in camera co of another keyframe. The residual is the
// bearing difference on the observation's tangent plane, scaled to (approximately) pixels.
struct BearingFactor {
  BearingFactor(const Eigen::Vector3d& b_a, const Eigen::Vector3d& b_o, const SE3& T_imu_ca, const SE3& T_imu_co, double scale)
      : b_a_(b_a), b_o_(b_o), T_imu_ca_(T_imu_ca), T_co_imu_(T_imu_co.Inverse()), scale_(scale) {
    // Tangent basis of b_o.
    Eigen::Vector3d tmp = std::abs(b_o.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d e1 = b_o.cross(tmp).normalized(), e2 = b_o.cross(e1);
    basis_.row(0) = e1.transpose();
    basis_.row(1) = e2.transpose();
  }

  template <typename T>
  bool operator()(const T* pose_a, const T* pose_o, const T* inv_depth, T* residual) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_a(pose_a), p_o(pose_o);
    const Eigen::Map<const Eigen::Quaternion<T>> q_a(pose_a + 3), q_o(pose_o + 3);
    const V3 p_ca = b_a_.cast<T>() / inv_depth[0];
    const V3 p_imu_a = T_imu_ca_.rotation().cast<T>() * p_ca + T_imu_ca_.translation().cast<T>();
    const V3 p_w = q_a * p_imu_a + p_a;
    const V3 p_imu_o = q_o.conjugate() * (p_w - p_o);
    const V3 p_co = T_co_imu_.rotation().cast<T>() * p_imu_o + T_co_imu_.translation().cast<T>();
    const V3 b = p_co / p_co.norm();
    Eigen::Map<Eigen::Matrix<T, 2, 1>> r(residual);
    r = T(scale_) * (basis_.cast<T>() * (b - b_o_.cast<T>()));
    return true;
  }

  Eigen::Vector3d b_a_, b_o_;
  SE3 T_imu_ca_, T_co_imu_;
  double scale_;
  Eigen::Matrix<double, 2, 3> basis_;
};

// One keyframe, two cameras (a cross-camera match): only the inverse depth is involved.
struct StereoBearingFactor {
  StereoBearingFactor(const Eigen::Vector3d& b_a, const Eigen::Vector3d& b_o, const SE3& T_imu_ca, const SE3& T_imu_co, double scale)
      : f_(b_a, b_o, T_imu_ca, T_imu_co, scale) {}
  template <typename T>
  bool operator()(const T* inv_depth, T* residual) const {
    const T identity[7] = {T(0), T(0), T(0), T(0), T(0), T(0), T(1)};
    return f_(identity, identity, inv_depth, residual);
  }
  BearingFactor f_;
};

// A Gaussian prior linearized at x_lin: r = r0 + J (x [-] x_lin), over several parameter blocks
// with their manifolds (the marginalization prior and the initial prior).
class PriorFactor : public ceres::CostFunction {
 public:
  struct Block {
    double* param;                    // The live parameter block.
    std::vector<double> x_lin;        // Its value at linearization.
    const ceres::Manifold* manifold;  // Null: Euclidean.
    int ambient = 0, tangent = 0;
  };
  PriorFactor(std::vector<Block> blocks, Eigen::MatrixXd J, Eigen::VectorXd r0) : blocks_(std::move(blocks)), J_(std::move(J)), r0_(std::move(r0)) {
    set_num_residuals(static_cast<int>(r0_.size()));
    for (const Block& b : blocks_) mutable_parameter_block_sizes()->push_back(b.ambient);
  }
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    Eigen::VectorXd dx(J_.cols());
    int off = 0;
    for (size_t k = 0; k < blocks_.size(); ++k) {
      const Block& b = blocks_[k];
      if (b.manifold) {
        b.manifold->Minus(params[k], b.x_lin.data(), dx.data() + off);
      } else {
        for (int i = 0; i < b.tangent; ++i) dx[off + i] = params[k][i] - b.x_lin[i];
      }
      off += b.tangent;
    }
    Eigen::Map<Eigen::VectorXd>(residuals, r0_.size()) = r0_ + J_ * dx;
    if (jacobians) {
      off = 0;
      for (size_t k = 0; k < blocks_.size(); ++k) {
        const Block& b = blocks_[k];
        if (jacobians[k]) {
          Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Jk(jacobians[k], r0_.size(), b.ambient);
          if (b.manifold) {
            Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> M(b.tangent, b.ambient);
            b.manifold->MinusJacobian(params[k], M.data());
            Jk = J_.middleCols(off, b.tangent) * M;
          } else {
            Jk = J_.middleCols(off, b.tangent);
          }
        }
        off += b.tangent;
      }
    }
    return true;
  }
  const std::vector<Block>& blocks() const { return blocks_; }
  const Eigen::MatrixXd& J() const { return J_; }
  const Eigen::VectorXd& r0() const { return r0_; }

 private:
  std::vector<Block> blocks_;
  Eigen::MatrixXd J_;
  Eigen::VectorXd r0_;
};

}  // namespace omni::vio::internal
