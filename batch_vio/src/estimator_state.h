#pragma once
// The estimator's state (internal to batch_vio): keyframes, landmarks, factors and the
// marginalization's terms, shared by its three files: estimator.cc (the state and the per-frame
// flow), estimator_factors.cc (building the window's factors, the solve, outliers) and
// estimator_marginalization.cc (the prior from the dropped keyframe).

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "factors.h"
#include "omni/vio/estimator.h"
#include "window_solver.h"

namespace omni::vio {

using internal::BearingFactor;
using internal::CalibratedBearingFactor;
using internal::ImuFactor;
using internal::PriorFactor;
using internal::StereoBearingFactor;
using internal::WindowSolver;

inline const PoseManifold& ThePoseManifold() {
  static const PoseManifold m;
  return m;
}

// A block's place in the linearized system: its offset and sizes (ambient as stored, tangent as
// perturbed) and its manifold (null: Euclidean).
struct BlockInfo {
  int offset = 0, ambient = 0, tangent = 0;
  const ceres::Manifold* manifold = nullptr;
};

struct Estimator::KeyFrame {
  int64_t id = 0;
  int64_t t_ns = 0;  // IMU clock.
  double pose[7] = {0, 0, 0, 0, 0, 0, 1};
  double sb[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  std::unique_ptr<Preintegration> pre;  // From the previous keyframe to this one.
  // The IMU had not reached the keyframe's time when `pre` was made (a positive camera-IMU
  // timeshift: the image's IMU time is after its stamp, and the log's or the link's order is by
  // stamp): its end was extrapolated, and the next keyframe integrates it again.
  bool imu_incomplete = false;
  Eigen::Vector3d p() const { return Eigen::Vector3d(pose[0], pose[1], pose[2]); }
  Eigen::Quaterniond q() const { return Eigen::Quaterniond(pose[6], pose[3], pose[4], pose[5]); }
  Eigen::Vector3d v() const { return Eigen::Vector3d(sb[0], sb[1], sb[2]); }
  Eigen::Vector3d bg() const { return Eigen::Vector3d(sb[3], sb[4], sb[5]); }
  Eigen::Vector3d ba() const { return Eigen::Vector3d(sb[6], sb[7], sb[8]); }
  void Set(const Eigen::Vector3d& p, const Eigen::Quaterniond& q, const Eigen::Vector3d& v, const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) {
    const Eigen::Quaterniond qn = q.normalized();
    pose[0] = p.x(), pose[1] = p.y(), pose[2] = p.z(), pose[3] = qn.x(), pose[4] = qn.y(), pose[5] = qn.z(), pose[6] = qn.w();
    for (int i = 0; i < 3; ++i) sb[i] = v[i], sb[3 + i] = bg[i], sb[6 + i] = ba[i];
  }
  SE3 T() const { return SE3(q(), p()); }
};

struct Estimator::Landmark {
  uint64_t id = 0;
  int cam = 0;  // Index into cameras_.
  int64_t anchor_kf = 0;
  Eigen::Vector3d b_anchor;
  Eigen::Vector3d v_anchor = Eigen::Vector3d::Zero();  // Its image velocity (the time offset's model), 1/s.
  double rho = 0.2;
  bool triangulated = false;
  struct Obs {
    Eigen::Vector3d b;  // Unit bearing, camera frame.
    Eigen::Vector3d v;  // Its image velocity, 1/s.
  };
  // (keyframe, camera) -> observation: other keyframes' observations, and other cameras' in any
  // keyframe (cross-camera matches); never the anchor itself.
  std::map<std::pair<int64_t, int>, Obs> obs;
};

struct Estimator::BearingCost {
  std::unique_ptr<ceres::CostFunction> cost;
  std::vector<double*> params;
  double sigma = 1;  // The factor's pixel noise (its Huber threshold is huber_px / sigma in its units).
};

struct Estimator::Prior {
  std::vector<PriorFactor::Block> blocks;
  Eigen::MatrixXd J;
  Eigen::VectorXd r0;
};
struct Estimator::MarginalTerm {
  std::unique_ptr<ceres::CostFunction> cost;
  std::vector<double*> params;
  double huber = 0;  // 0: no loss.
};

struct Estimator::Linearization {
  // Blocks in order: the eliminated ones first (the keyframe's pose and speed/biases, then its
  // landmarks' inverse depths), then the kept ones.
  std::vector<double*> order;
  std::map<double*, BlockInfo> index;
  int eliminated_dim = 0;
  Eigen::MatrixXd H;  // J^T J (robust weights applied), tangent space.
  Eigen::VectorXd g;  // J^T r.
};

}  // namespace omni::vio
