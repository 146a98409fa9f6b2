// Marginalization: the oldest keyframe's factors linearized, its states eliminated by the Schur
// complement into a prior on what stays; dropping it.
#include <cmath>

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include "estimator_state.h"
#include "schur.h"

namespace omni::vio {

std::vector<Estimator::MarginalTerm> Estimator::MarginalTerms(std::vector<double*>* eliminated) {
  KeyFrame* old = kfs_.front().get();
  std::vector<MarginalTerm> terms;
  terms.push_back({std::make_unique<ceres::AutoDiffCostFunction<ImuFactor, 15, 7, 9, 7, 9>>(new ImuFactor(kfs_[1]->pre.get(), gravity_)),
                   {old->pose, old->sb, kfs_[1]->pose, kfs_[1]->sb},
                   0});
  if (prior_) {
    std::vector<double*> params;
    for (const auto& b : prior_->blocks) params.push_back(b.param);
    terms.push_back({std::make_unique<PriorFactor>(prior_->blocks, prior_->J, prior_->r0), params, 0});
  }
  std::map<int64_t, KeyFrame*> by_id;
  for (auto& kf : kfs_) by_id[kf->id] = kf.get();
  *eliminated = {old->pose, old->sb};
  for (auto& [id, l] : landmarks_) {
    if (l.anchor_kf != old->id || !l.triangulated) continue;
    bool any = false;
    for (const auto& [key_o, ob] : l.obs) {
      auto o = by_id.find(key_o.first);
      if (o == by_id.end()) continue;
      BearingCost c = MakeBearingCost(l, key_o, *old, *o->second);
      terms.push_back({std::move(c.cost), std::move(c.params), o_.huber_px / c.sigma});
      any = true;
    }
    if (any) eliminated->push_back(&l.rho);
  }
  return terms;
}

Estimator::Linearization Estimator::Linearize(const std::vector<MarginalTerm>& terms, const std::vector<double*>& eliminated) const {
  Linearization lin;
  int n = 0;
  const auto add = [&](double* p) {
    if (lin.index.count(p)) return;
    bool is_pose = false, is_sb = false;  // A keyframe's pose or a camera's extrinsics; a speed/biases block.
    for (const auto& kf : kfs_) is_pose = is_pose || kf->pose == p, is_sb = is_sb || kf->sb == p;
    for (const auto& e : ext_) is_pose = is_pose || e.data() == p;
    BlockInfo info;
    info.ambient = is_pose ? 7 : is_sb ? 9 : 1;
    info.tangent = is_pose ? 6 : info.ambient;
    info.manifold = is_pose ? &ThePoseManifold() : nullptr;
    info.offset = n;
    n += info.tangent;
    lin.index[p] = info;
    lin.order.push_back(p);
  };
  for (double* p : eliminated) add(p);
  lin.eliminated_dim = n;
  for (const MarginalTerm& t : terms) {
    for (double* p : t.params) add(p);
  }
  lin.H = Eigen::MatrixXd::Zero(n, n);
  lin.g = Eigen::VectorXd::Zero(n);
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  for (const MarginalTerm& t : terms) {
    const int nr = t.cost->num_residuals();
    Eigen::VectorXd r(nr);
    std::vector<RowMajor> J(t.params.size());
    std::vector<double*> jac_ptrs;
    for (size_t k = 0; k < t.params.size(); ++k) {
      J[k].resize(nr, lin.index.at(t.params[k]).ambient);
      jac_ptrs.push_back(J[k].data());
    }
    if (!t.cost->Evaluate(t.params.data(), r.data(), jac_ptrs.data())) continue;
    const double w = internal::HuberOf(r.squaredNorm(), t.huber).scale;  // On residual and Jacobian.
    r *= w;
    std::vector<Eigen::MatrixXd> Jt(t.params.size());
    for (size_t k = 0; k < t.params.size(); ++k) {
      const BlockInfo& info = lin.index.at(t.params[k]);
      if (info.manifold) {
        RowMajor P(info.ambient, info.tangent);
        info.manifold->PlusJacobian(t.params[k], P.data());
        Jt[k] = w * J[k] * P;
      } else {
        Jt[k] = w * J[k];
      }
    }
    for (size_t a = 0; a < t.params.size(); ++a) {
      const BlockInfo& ia = lin.index.at(t.params[a]);
      lin.g.segment(ia.offset, ia.tangent) += Jt[a].transpose() * r;
      for (size_t b = 0; b < t.params.size(); ++b) {
        const BlockInfo& ib = lin.index.at(t.params[b]);
        lin.H.block(ia.offset, ib.offset, ia.tangent, ib.tangent) += Jt[a].transpose() * Jt[b];
      }
    }
  }
  return lin;
}

void Estimator::Marginalize() {
  std::vector<double*> eliminated;
  const std::vector<MarginalTerm> terms = MarginalTerms(&eliminated);
  const Linearization lin = Linearize(terms, eliminated);
  // Schur complement onto the kept blocks. The eliminated part is the keyframe (15) and its
  // landmarks, whose block is diagonal: the landmarks go first (a division each), then the
  // keyframe's 15 x 15 through its pseudo-inverse.
  constexpr int kKeyframeDim = 15;
  const int n = static_cast<int>(lin.g.size()), m = lin.eliminated_dim, nl = m - kKeyframeDim;
  std::vector<int> dense(kKeyframeDim), land(nl);
  std::iota(dense.begin(), dense.end(), 0);
  for (int i = m; i < n; ++i) dense.push_back(i);
  std::iota(land.begin(), land.end(), kKeyframeDim);
  const Eigen::VectorXd g_d = lin.g(dense), g_l = lin.g(land);
  const SchurReduced no_landmarks = EliminateDiagonalBlock(lin.H(dense, dense), lin.H(dense, land), lin.H.diagonal()(land), 1e-8, &g_d, &g_l);
  const SchurReduced kept = EliminateLeadingBlock(no_landmarks.H, no_landmarks.g, kKeyframeDim, 1e-8);
  // The prior as a linear residual J dx + r0 with J^T J = H and J^T r0 = g, over the
  // information's well-determined directions.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ep(0.5 * (kept.H + kept.H.transpose()));
  std::vector<int> keep;
  for (int i = 0; i < kept.H.rows(); ++i) {
    if (ep.eigenvalues()[i] > 1e-8) keep.push_back(i);
  }
  auto prior = std::make_unique<Prior>();
  prior->J.resize(static_cast<int>(keep.size()), kept.H.rows());
  prior->r0.resize(static_cast<int>(keep.size()));
  for (size_t i = 0; i < keep.size(); ++i) {
    const double l = ep.eigenvalues()[keep[i]];
    const Eigen::VectorXd v = ep.eigenvectors().col(keep[i]);
    prior->J.row(static_cast<int>(i)) = std::sqrt(l) * v.transpose();
    prior->r0[static_cast<int>(i)] = v.dot(kept.g) / std::sqrt(l);
  }
  for (size_t i = eliminated.size(); i < lin.order.size(); ++i) {
    double* p = lin.order[i];
    const BlockInfo& info = lin.index.at(p);
    prior->blocks.push_back({p, std::vector<double>(p, p + info.ambient), info.manifold, info.ambient, info.tangent});
  }
  prior_ = std::move(prior);
  DropOldestKeyframe();
}

void Estimator::DropOldestKeyframe() {
  // Its landmarks move to their next observation (shifting their depth) or go.
  const KeyFrame* old = kfs_.front().get();
  std::map<int64_t, KeyFrame*> by_id;
  for (auto& kf : kfs_) by_id[kf->id] = kf.get();
  const SE3 T_old = old->T();
  for (auto it = landmarks_.begin(); it != landmarks_.end();) {
    Landmark& l = it->second;
    if (l.anchor_kf != old->id) {
      for (auto ob = l.obs.begin(); ob != l.obs.end();) ob = ob->first.first == old->id ? l.obs.erase(ob) : std::next(ob);
      ++it;
      continue;
    }
    std::optional<std::pair<int64_t, int>> next;
    for (const auto& [key, b] : l.obs) {
      if (by_id.count(key.first) && key.first != old->id) {
        next = key;
        break;
      }
    }
    if (!next || !o_.reanchor_landmarks) {
      it = landmarks_.erase(it);
      continue;
    }
    const Eigen::Vector3d X = T_old * (T_imu_cam_[l.cam] * (l.b_anchor / l.rho));
    const Eigen::Vector3d Xc = (by_id[next->first]->T() * T_imu_cam_[next->second]).Inverse() * X;
    l.anchor_kf = next->first;
    l.cam = next->second;
    l.b_anchor = l.obs[*next].b;
    l.v_anchor = l.obs[*next].v;
    for (auto ob = l.obs.begin(); ob != l.obs.end();) ob = ob->first.first == old->id || ob->first == *next ? l.obs.erase(ob) : std::next(ob);
    const double depth = Xc.norm();
    l.rho = std::clamp(1.0 / std::max(depth, 1e-3), 1.0 / o_.max_landmark_depth_m, 1.0 / o_.min_landmark_depth_m);
    ++it;
  }
  kfs_.pop_front();
}
}  // namespace omni::vio
