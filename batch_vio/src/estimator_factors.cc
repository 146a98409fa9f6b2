// The window's factors (IMU, bearings, priors), its solve, the covariance and the outliers.
#include <cmath>

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include "estimator_state.h"
#include "schur.h"

namespace omni::vio {

double Estimator::Sigma(const KeyFrame& anchor, const KeyFrame& obs) const {
  return o_.pixel_sigma + o_.pixel_sigma_per_s * std::abs(obs.t_ns - anchor.t_ns) * 1e-9;
}

Estimator::BearingCost Estimator::MakeBearingCost(Landmark& l, const std::pair<int64_t, int>& key_o, KeyFrame& anchor, KeyFrame& obs) {
  const Landmark::Obs& ob = l.obs.at(key_o);
  BearingCost c;
  c.sigma = Sigma(anchor, obs);
  const double scale = focal_px_ / c.sigma;
  const int co = key_o.second;
  const bool two_keyframes = key_o.first != l.anchor_kf;
  if (!o_.estimate_extrinsics && !o_.estimate_time_offset) {  // The fixed calibration's factors.
    if (two_keyframes) {
      c.cost = std::make_unique<BearingFactor>(l.b_anchor, ob.b, T_imu_cam_[l.cam], T_imu_cam_[co], scale);
      c.params = {anchor.pose, obs.pose, &l.rho};
    } else {
      c.cost = std::make_unique<StereoBearingFactor>(l.b_anchor, ob.b, T_imu_cam_[l.cam], T_imu_cam_[co], scale);
      c.params = {&l.rho};
    }
    return c;
  }
  CalibratedBearingFactor::Layout layout;
  layout.two_keyframes = two_keyframes;
  layout.extrinsics = o_.estimate_extrinsics;
  layout.same_camera = co == l.cam;
  layout.time_offset = o_.estimate_time_offset;
  c.cost = std::make_unique<CalibratedBearingFactor>(l.b_anchor, l.v_anchor, ob.b, ob.v, T_imu_cam_[l.cam], T_imu_cam_[co], scale, layout);
  if (two_keyframes) c.params = {anchor.pose, obs.pose};
  c.params.push_back(&l.rho);
  if (layout.extrinsics) {
    c.params.push_back(ext_[l.cam].data());
    if (!layout.same_camera) c.params.push_back(ext_[co].data());
  }
  if (layout.time_offset) c.params.push_back(&td_);
  return c;
}

void Estimator::Solve(FrameUpdate* up) {
  std::map<int64_t, KeyFrame*> by_id;
  for (auto& kf : kfs_) by_id[kf->id] = kf.get();
  // The window's problem (window_solver.h): keyframes' blocks first (the covariance reads them
  // at the start of the tangent vector), then the calibration's, then the landmarks' depths.
  WindowSolver ws;
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  const auto add = [&](ceres::CostFunction* c, double huber, const std::vector<double*>& params) {
    costs.emplace_back(c);
    ws.AddResidual(c, huber, params);
  };
  for (auto& kf : kfs_) {
    ws.AddDenseBlock(kf->pose, 7, &ThePoseManifold());
    ws.AddDenseBlock(kf->sb, 9);
  }
  if (o_.estimate_extrinsics) {
    // Each camera's extrinsics near the calibration (the prior's tangent is Ceres' half-angle).
    Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Zero();
    const double sigma_rad = o_.extrinsic_sigma_deg * M_PI / 180.0;
    for (int i = 0; i < 3; ++i) J(i, i) = 1.0 / o_.extrinsic_sigma_m, J(3 + i, 3 + i) = 2.0 / sigma_rad;
    for (size_t c = 0; c < ext_.size(); ++c) {
      ws.AddDenseBlock(ext_[c].data(), 7, &ThePoseManifold());
      const Eigen::Quaterniond q = T_imu_cam_calib_[c].so3();
      const Eigen::Vector3d t = T_imu_cam_calib_[c].translation();
      std::vector<PriorFactor::Block> b = {{ext_[c].data(), {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}, &ThePoseManifold(), 7, 6}};
      add(new PriorFactor(std::move(b), J, Eigen::VectorXd::Zero(6)), 0, {ext_[c].data()});
    }
  }
  if (o_.estimate_time_offset) {
    ws.AddDenseBlock(&td_, 1, nullptr, -o_.max_time_offset_s, o_.max_time_offset_s);
    std::vector<PriorFactor::Block> b = {{&td_, {0.0}, nullptr, 1, 1}};
    add(new PriorFactor(std::move(b), Eigen::MatrixXd::Constant(1, 1, 1.0 / o_.time_offset_sigma_s), Eigen::VectorXd::Zero(1)), 0, {&td_});
  }
  for (size_t i = 1; i < kfs_.size(); ++i) {
    add(new ceres::AutoDiffCostFunction<ImuFactor, 15, 7, 9, 7, 9>(new ImuFactor(kfs_[i]->pre.get(), gravity_)), 0,
        {kfs_[i - 1]->pose, kfs_[i - 1]->sb, kfs_[i]->pose, kfs_[i]->sb});
  }
  if (prior_) {
    std::vector<double*> params;
    for (const auto& b : prior_->blocks) params.push_back(b.param);
    add(new PriorFactor(prior_->blocks, prior_->J, prior_->r0), 0, params);
  }
  int used = 0;
  for (auto& [id, l] : landmarks_) {
    auto anchor = by_id.find(l.anchor_kf);
    if (anchor == by_id.end() || l.obs.empty()) continue;
    if (!l.triangulated) {
      // Two-ray triangulation between the anchor and the latest observation.
      const auto& [key_o, ob] = *l.obs.rbegin();
      const SE3 Ta = anchor->second->T() * T_imu_cam_[l.cam], To = by_id[key_o.first]->T() * T_imu_cam_[key_o.second];
      const Eigen::Vector3d da = Ta.rotation() * l.b_anchor, d_o = To.rotation() * ob.b, w = Ta.translation() - To.translation();
      const double a = da.dot(da), b = da.dot(d_o), c = d_o.dot(d_o), d = da.dot(w), e = d_o.dot(w), den = a * c - b * b;
      if (den > 1e-6) {
        const double s = (b * e - c * d) / den;
        if (s > o_.min_landmark_depth_m && s < o_.max_landmark_depth_m) l.rho = 1.0 / s;
      }
      l.triangulated = true;
    }
    ws.AddScalarBlock(&l.rho, 1.0 / o_.max_landmark_depth_m, 1.0 / o_.min_landmark_depth_m);
    for (const auto& [key_o, ob] : l.obs) {
      auto o = by_id.find(key_o.first);
      if (o == by_id.end()) continue;
      BearingCost c = MakeBearingCost(l, key_o, *anchor->second, *o->second);
      add(c.cost.release(), o_.huber_px / c.sigma, c.params);
    }
    ++used;
  }
  up->landmarks = used;
  WindowSolver::Options so;
  so.max_iterations = o_.max_iterations;
  so.function_tolerance = o_.function_tolerance;
  so.max_time_s = o_.max_solver_time_s;
  const auto t0 = std::chrono::steady_clock::now();
  const WindowSolver::Summary summary = ws.Solve(so);
  up->solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  up->iterations = summary.iterations;
  if (o_.estimate_covariance) EstimateCovariance(&ws);
}

void Estimator::EstimateCovariance(WindowSolver* ws) {
  // The information H = J^T J at the solution (robust weights applied), in the tangent spaces:
  // keyframes (pose 6 + speed/biases 9 each) first, then the landmarks' inverse depths; the
  // calibration's blocks, when estimated, are held (conditioned on). Each bearing residual
  // touches one landmark, so their block of H is diagonal and the Schur complement
  // S = A - B C^-1 B^T is cheap; the newest keyframe's covariance is its block of S^-1.
  window_has_cov_ = false;
  const int nk = 15 * static_cast<int>(kfs_.size());
  Eigen::MatrixXd A, B;
  Eigen::VectorXd C;
  if (!ws->Information(nk, &A, &B, &C)) return;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(EliminateDiagonalBlock(A, B, C, 1e-12).H);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return;
  // The newest keyframe's columns: pose (p, theta) and the speed in its speed/bias block.
  const int o = nk - 15;
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(nk, 9);
  for (int i = 0; i < 6; ++i) E(o + i, i) = 1;
  for (int i = 0; i < 3; ++i) E(o + 6 + i, 6 + i) = 1;
  // Ceres' quaternion tangent d rotates by 2|d| (q_d = [cos|d|, sin|d| d/|d|], applied on the
  // left, so a world-side perturbation): the attitude's rotation vector is 2d.
  Eigen::Matrix<double, 9, 1> scale;
  scale << 1, 1, 1, 2, 2, 2, 1, 1, 1;
  const Eigen::MatrixXd cov = scale.asDiagonal() * (E.transpose() * ldlt.solve(E)) * scale.asDiagonal();
  if (!cov.allFinite() || cov.diagonal().minCoeff() <= 0) return;
  window_cov_ = 0.5 * (cov + cov.transpose());
  window_has_cov_ = true;
}

void Estimator::RemoveOutliers() {
  std::map<int64_t, KeyFrame*> by_id;
  for (auto& kf : kfs_) by_id[kf->id] = kf.get();
  for (auto it = landmarks_.begin(); it != landmarks_.end();) {
    Landmark& l = it->second;
    auto anchor = by_id.find(l.anchor_kf);
    if (anchor == by_id.end()) {
      ++it;
      continue;
    }
    for (auto ob = l.obs.begin(); ob != l.obs.end();) {
      auto o = by_id.find(ob->first.first);
      if (o == by_id.end()) {
        ++ob;
        continue;
      }
      const BearingCost c = MakeBearingCost(l, ob->first, *anchor->second, *o->second);
      double r[2];
      c.cost->Evaluate(c.params.data(), r, nullptr);
      ob = std::hypot(r[0], r[1]) * c.sigma > o_.outlier_px ? l.obs.erase(ob) : std::next(ob);
    }
    ++it;
  }
}
}  // namespace omni::vio
