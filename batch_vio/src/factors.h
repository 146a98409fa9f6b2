#pragma once
// Ceres residuals of the sliding window (internal). Parameter layouts:
//   pose[7] = p_world_imu (3), q_world_imu (x, y, z, w: Eigen's memory order, EigenQuaternionManifold)
//   speed_bias[9] = v_world (3), gyro bias (3), accelerometer bias (3)
//   inv_depth[1] = 1 / distance along the anchor bearing, 1/m.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "omni/core/ceres_pose.h"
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
// Analytic Jacobians (rotations perturbed on the left, as EigenQuaternionManifold does):
//   p_w = R_a (R_ic b_a / rho + t_ic) + p_a,  p_co = R_ci R_o^T (p_w - p_o) + t_ci,
//   r = s B (p_co / |p_co| - b_o),  dr/dp_co = s B (I - b b^T) / |p_co|.
// Calibration, when estimated: the extrinsics T_imu_ca / T_imu_co as blocks laid out like a pose
// (t, q), and the camera-IMU time offset td (s; an image stamped t was taken at t + td on the IMU
// clock): each bearing moves back along its image velocity v to the keyframe's time,
// b(td) = normalize(b - td v) (VINS-Mono's feature-velocity model, first order in td).
class BearingFactor : public ceres::SizedCostFunction<2, 7, 7, 1> {
 public:
  BearingFactor(const Eigen::Vector3d& b_a, const Eigen::Vector3d& b_o, const SE3& T_imu_ca, const SE3& T_imu_co, double scale,
                const Eigen::Vector3d& v_a = Eigen::Vector3d::Zero(), const Eigen::Vector3d& v_o = Eigen::Vector3d::Zero())
      : b_a_(b_a), b_o_(b_o), v_a_(v_a), v_o_(v_o), R_ic_(T_imu_ca.rotation()), t_ic_(T_imu_ca.translation()), scale_(scale) {
    const SE3 T_co_imu = T_imu_co.Inverse();
    R_ci_ = T_co_imu.rotation(), t_ci_ = T_co_imu.translation();
    // Tangent basis of b_o.
    Eigen::Vector3d tmp = std::abs(b_o.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d e1 = b_o.cross(tmp).normalized(), e2 = b_o.cross(e1);
    basis_.row(0) = e1.transpose();
    basis_.row(1) = e2.transpose();
  }

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    return Eval(params[0], params[1], params[2][0], residuals, jacobians);
  }

  // Residual only (outlier checks).
  void Residual(const double* pose_a, const double* pose_o, double rho, double* r) const { Eval(pose_a, pose_o, rho, r, nullptr); }

  // jacobians: [pose_a 2x7, pose_o 2x7, rho 2x1], row-major; any may be null.
  bool Eval(const double* pose_a, const double* pose_o, double rho, double* residuals, double** jacobians) const {
    return EvalCalibrated(pose_a, pose_o, rho, nullptr, nullptr, nullptr, residuals, jacobians);
  }

  // With the calibration: ext_a / ext_o (t_imu_cam, q_imu_cam) and td, each null for the fixed
  // value given at construction (td: 0). jacobians: [pose_a 2x7, pose_o 2x7, rho 2x1, ext_a 2x7,
  // ext_o 2x7, td 2x1], row-major; any may be null (and the array itself).
  bool EvalCalibrated(const double* pose_a, const double* pose_o, double rho, const double* ext_a, const double* ext_o, const double* td,
                      double* residuals, double** jacobians) const {
    using M3 = Eigen::Matrix3d;
    using V3 = Eigen::Vector3d;
    const Eigen::Map<const V3> p_a(pose_a), p_o(pose_o);
    const Eigen::Map<const Eigen::Quaterniond> q_a(pose_a + 3), q_o(pose_o + 3);
    const M3 R_a = q_a.toRotationMatrix(), R_o = q_o.toRotationMatrix();
    M3 R_ic = R_ic_, R_ci = R_ci_;
    V3 t_ic = t_ic_, t_ci = t_ci_;
    if (ext_a) R_ic = Eigen::Map<const Eigen::Quaterniond>(ext_a + 3).toRotationMatrix(), t_ic = Eigen::Map<const V3>(ext_a);
    M3 R_ico;
    V3 t_ico;
    if (ext_o) {
      R_ico = Eigen::Map<const Eigen::Quaterniond>(ext_o + 3).toRotationMatrix(), t_ico = Eigen::Map<const V3>(ext_o);
      R_ci = R_ico.transpose(), t_ci = -(R_ci * t_ico);
    }
    V3 b_a = b_a_, b_o = b_o_;
    double n_a = 1, n_o = 1;
    if (td) {
      b_a = b_a_ - *td * v_a_, n_a = b_a.norm(), b_a /= n_a;
      b_o = b_o_ - *td * v_o_, n_o = b_o.norm(), b_o /= n_o;
    }
    const V3 p_ca = b_a / rho;
    const V3 p_imu_a = R_ic * p_ca + t_ic;
    const V3 Rp = R_a * p_imu_a;
    const V3 d = Rp + p_a - p_o;
    const V3 p_imu_o = R_o.transpose() * d;
    const V3 p_co = R_ci * p_imu_o + t_ci;
    const double n = p_co.norm();
    const V3 b = p_co / n;
    Eigen::Map<Eigen::Vector2d> r(residuals);
    r = scale_ * (basis_ * (b - b_o));
    if (!jacobians) return true;
    const Eigen::Matrix<double, 2, 3> A = (scale_ / n) * basis_ * (M3::Identity() - b * b.transpose());
    const Eigen::Matrix<double, 2, 3> A_o = A * R_ci;              // d r / d p_imu_o.
    const Eigen::Matrix<double, 2, 3> A_w = A_o * R_o.transpose();  // d r / d p_w.
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[0]);
      J.leftCols<3>() = A_w;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(pose_a + 3, -A_w * Skew(Rp));
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[1]);
      J.leftCols<3>() = -A_w;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(pose_o + 3, A_w * Skew(d));
    }
    if (jacobians[2]) {
      Eigen::Map<Eigen::Vector2d> J(jacobians[2]);
      J = A_w * (R_a * R_ic * (-b_a / (rho * rho)));
    }
    if (ext_a && jacobians[3]) {
      // p_imu_a = R_ic p_ca + t_ic; R_ic -> Exp(theta) R_ic moves it by -[R_ic p_ca]x theta.
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[3]);
      const Eigen::Matrix<double, 2, 3> A_ia = A_w * R_a;
      J.leftCols<3>() = A_ia;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(ext_a + 3, -A_ia * Skew(R_ic * p_ca));
    }
    if (ext_o && jacobians[4]) {
      // p_co = R_ico^T (p_imu_o - t_ico); R_ico -> Exp(theta) R_ico moves it by R_ico^T [u]x theta.
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[4]);
      J.leftCols<3>() = -A_o;
      J.rightCols<4>() = QuaternionAmbientJacobian<2>(ext_o + 3, A_o * Skew(p_imu_o - t_ico));
    }
    if (td && jacobians[5]) {
      // d normalize(u) / du = (I - b b^T) / |u|, du / d td = -v.
      const V3 db_a = -(M3::Identity() - b_a * b_a.transpose()) * v_a_ / n_a;
      const V3 db_o = -(M3::Identity() - b_o * b_o.transpose()) * v_o_ / n_o;
      Eigen::Map<Eigen::Vector2d> J(jacobians[5]);
      J = A_w * (R_a * R_ic * (db_a / rho)) - scale_ * (basis_ * db_o);
    }
    return true;
  }

 private:
  static Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
    Eigen::Matrix3d S;
    S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return S;
  }
  Eigen::Vector3d b_a_, b_o_;
  Eigen::Vector3d v_a_, v_o_;  // Image velocities of the bearings, 1/s.
  Eigen::Matrix3d R_ic_;       // Anchor camera to IMU.
  Eigen::Vector3d t_ic_;
  Eigen::Matrix3d R_ci_;  // IMU to observing camera.
  Eigen::Vector3d t_ci_;
  double scale_;
  Eigen::Matrix<double, 2, 3> basis_;
};

// One keyframe, two cameras (a cross-camera match): only the inverse depth is involved.
class StereoBearingFactor : public ceres::SizedCostFunction<2, 1> {
 public:
  StereoBearingFactor(const Eigen::Vector3d& b_a, const Eigen::Vector3d& b_o, const SE3& T_imu_ca, const SE3& T_imu_co, double scale)
      : f_(b_a, b_o, T_imu_ca, T_imu_co, scale) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    double* J[3] = {nullptr, nullptr, jacobians ? jacobians[0] : nullptr};
    return f_.Eval(kIdentity, kIdentity, params[0][0], residuals, jacobians ? J : nullptr);
  }
  void Residual(double rho, double* r) const { f_.Residual(kIdentity, kIdentity, rho, r); }

 private:
  static constexpr double kIdentity[7] = {0, 0, 0, 0, 0, 0, 1};
  BearingFactor f_;
};

// The bearing factor with the calibration estimated: its parameter blocks, in order,
//   [pose_a, pose_o] (two keyframes; one keyframe: both identity, as StereoBearingFactor), rho,
//   [ext_a, ext_o] (extrinsics; one block when both observations are of the same camera), [td].
class CalibratedBearingFactor : public ceres::CostFunction {
 public:
  struct Layout {
    bool two_keyframes = true;
    bool extrinsics = false;
    bool same_camera = false;  // ca == co (with extrinsics: one block).
    bool time_offset = false;
  };
  CalibratedBearingFactor(const Eigen::Vector3d& b_a, const Eigen::Vector3d& v_a, const Eigen::Vector3d& b_o, const Eigen::Vector3d& v_o,
                          const SE3& T_imu_ca, const SE3& T_imu_co, double scale, Layout layout)
      : f_(b_a, b_o, T_imu_ca, T_imu_co, scale, v_a, v_o), l_(layout) {
    set_num_residuals(2);
    auto* sizes = mutable_parameter_block_sizes();
    if (l_.two_keyframes) sizes->push_back(7), sizes->push_back(7);
    sizes->push_back(1);
    if (l_.extrinsics) {
      sizes->push_back(7);
      if (!l_.same_camera) sizes->push_back(7);
    }
    if (l_.time_offset) sizes->push_back(1);
  }
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    int k = 0;
    const double* pose_a = kIdentity;
    const double* pose_o = kIdentity;
    int i_pa = -1, i_po = -1, i_ea = -1, i_eo = -1, i_td = -1;
    if (l_.two_keyframes) i_pa = k, pose_a = params[k++], i_po = k, pose_o = params[k++];
    const int i_rho = k++;
    const double* ext_a = nullptr;
    const double* ext_o = nullptr;
    if (l_.extrinsics) {
      i_ea = k, ext_a = params[k++];
      if (l_.same_camera) {
        ext_o = ext_a;
      } else {
        i_eo = k, ext_o = params[k++];
      }
    }
    const double* td = nullptr;
    if (l_.time_offset) i_td = k, td = params[k++];
    if (!jacobians) return f_.EvalCalibrated(pose_a, pose_o, params[i_rho][0], ext_a, ext_o, td, residuals, nullptr);
    auto want = [&](int i) { return i >= 0 && jacobians[i] != nullptr; };
    const bool shared = l_.extrinsics && l_.same_camera && want(i_ea);
    double J_eo[14];
    double* J[6] = {want(i_pa) ? jacobians[i_pa] : nullptr, want(i_po) ? jacobians[i_po] : nullptr, jacobians[i_rho],
                    want(i_ea) ? jacobians[i_ea] : nullptr, shared ? J_eo : want(i_eo) ? jacobians[i_eo] : nullptr,
                    want(i_td) ? jacobians[i_td] : nullptr};
    if (!f_.EvalCalibrated(pose_a, pose_o, params[i_rho][0], ext_a, ext_o, td, residuals, J)) return false;
    if (shared) {
      for (int i = 0; i < 14; ++i) jacobians[i_ea][i] += J_eo[i];
    }
    return true;
  }
  void Residual(double const* const* params, double* r) const { Evaluate(params, r, nullptr); }

 private:
  static constexpr double kIdentity[7] = {0, 0, 0, 0, 0, 0, 1};
  BearingFactor f_;
  Layout l_;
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
