#include "omni/calibration/extrinsics.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <queue>

#include "omni/calibration/intrinsics.h"
#include "reprojection.h"

namespace omni::calibration {
namespace {

using internal::FromBlock;
using internal::ProjectOnly;
using internal::RigCornerCost;
using internal::ToBlock;
using internal::WithMath;

double AngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return 2.0 * std::asin(std::min(1.0, (a.conjugate() * b).vec().norm())) * 180.0 / M_PI;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The consensus of relative poses from many views: the one closest (rotation in degrees plus
// translation in centimetres, summed over the others) to all, then the rotation-and-translation
// mean of those within 3 median deviations of it.
SE3 Consensus(const std::vector<SE3>& c, double* rot_spread_deg, double* trans_spread_m) {
  auto dist = [](const SE3& a, const SE3& b) { return AngleDeg(a.so3(), b.so3()) + 100.0 * (a.translation() - b.translation()).norm(); };
  // The medoid on a bounded sample (quadratic in the count).
  const size_t step = std::max<size_t>(1, c.size() / 60);
  size_t best = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < c.size(); i += step) {
    double cost = 0;
    for (size_t j = 0; j < c.size(); j += step) cost += dist(c[i], c[j]);
    if (cost < best_cost) best_cost = cost, best = i;
  }
  std::vector<double> d;
  for (const SE3& x : c) d.push_back(dist(c[best], x));
  const double limit = 3.0 * Median(d) + 1e-9;
  Eigen::Vector4d qsum = Eigen::Vector4d::Zero();
  Eigen::Vector3d tsum = Eigen::Vector3d::Zero();
  int n = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    if (d[i] > limit) continue;
    Eigen::Vector4d q = c[i].so3().coeffs();
    if (q.dot(c[best].so3().coeffs()) < 0) q = -q;
    qsum += q;
    tsum += c[i].translation();
    ++n;
  }
  const SE3 mean(Eigen::Quaterniond(qsum / n).normalized(), tsum / n);
  std::vector<double> dr, dt;
  for (const SE3& x : c) {
    dr.push_back(AngleDeg(mean.so3(), x.so3()));
    dt.push_back((mean.translation() - x.translation()).norm());
  }
  *rot_spread_deg = Median(dr);
  *trans_spread_m = Median(dt);
  return mean;
}

}  // namespace

Status ExtrinsicsOptions::Validate() const {
  if (max_frame_sets < 3 || min_shared_views < 1) return InvalidArgumentError("max_frame_sets >= 3 and min_shared_views >= 1");
  if (!(max_view_rms_px > 0) || !(huber_px > 0)) return InvalidArgumentError("max_view_rms_px and huber_px must be positive");
  if (max_iterations < 1 || threads < 1) return InvalidArgumentError("max_iterations and threads must be >= 1");
  return Status::Ok();
}

std::string ExtrinsicsResult::BriefReport() const {
  std::string s = fmt::format("joint adjustment: rms {:.3f} px over {} frame sets\n", rms_px, frame_sets_used);
  for (size_t e = 0; e < cameras.size(); ++e) {
    const SE3 T_c0_c = T_cam_cam0[e].Inverse();
    s += fmt::format("  cam{}: rms {:.3f} px ({} corners), at [{:.4f} {:.4f} {:.4f}] m in cam{}\n", cameras[e], camera_rms_px[e], camera_corners[e],
                     T_c0_c.translation().x(), T_c0_c.translation().y(), T_c0_c.translation().z(), cameras[0]);
  }
  for (const CameraLink& l : links) {
    s += fmt::format("  cam{}-cam{}: {} shared frame sets (spread {:.2f} deg, {:.1f} mm)\n", l.a, l.b, l.shared_views, l.rotation_spread_deg,
                     1e3 * l.translation_spread_m);
  }
  return s;
}

Result<ExtrinsicsResult> CalibrateExtrinsics(const CalibrationTarget& target, const RecordingDetections& det,
                                             const std::vector<const CameraModel*>& models, const ExtrinsicsOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  const size_t E = det.cameras.size();
  if (models.size() != E) return InvalidArgumentError("one model per detected camera expected");
  if (E < 2) return FailedPreconditionError("extrinsics need at least two cameras");
  const size_t F = det.t_ns.size();
  // The target's pose in every view that fits well.
  std::vector<std::vector<std::optional<SE3>>> pose(E, std::vector<std::optional<SE3>>(F));
  for (size_t e = 0; e < E; ++e) {
    for (size_t f = 0; f < F; ++f) {
      if (det.views[e][f].ids.size() < 12) continue;
      double rms = 0;
      Result<SE3> T = EstimateTargetPose(target, det.views[e][f], *models[e], &rms);
      if (T.ok() && rms <= o.max_view_rms_px) pose[e][f] = *T;
    }
  }
  // Links: relative poses T_a_b = T_a_target T_b_target^-1 wherever both see the target.
  ExtrinsicsResult result;
  result.cameras = det.cameras;
  std::map<std::pair<size_t, size_t>, SE3> consensus;
  for (size_t a = 0; a < E; ++a) {
    for (size_t b = a + 1; b < E; ++b) {
      std::vector<SE3> rel;
      for (size_t f = 0; f < F; ++f) {
        if (pose[a][f] && pose[b][f]) rel.push_back(*pose[a][f] * pose[b][f]->Inverse());
      }
      if (static_cast<int>(rel.size()) < o.min_shared_views) continue;
      CameraLink link{det.cameras[a], det.cameras[b], static_cast<int>(rel.size()), 0, 0};
      consensus[{a, b}] = Consensus(rel, &link.rotation_spread_deg, &link.translation_spread_m);
      result.links.push_back(link);
    }
  }
  // A spanning tree from the first camera over the best-supported links (most shared views first).
  std::vector<std::optional<SE3>> T_e_0(E);
  T_e_0[0] = SE3();
  for (bool grew = true; grew;) {
    grew = false;
    int best = -1;
    const CameraLink* best_link = nullptr;
    for (const CameraLink& l : result.links) {
      const size_t a = det.Entry(l.a), b = det.Entry(l.b);
      if (T_e_0[a].has_value() == T_e_0[b].has_value()) continue;
      if (l.shared_views > best) best = l.shared_views, best_link = &l;
    }
    if (!best_link) break;
    const size_t a = det.Entry(best_link->a), b = det.Entry(best_link->b);
    const SE3& T_a_b = consensus[{a, b}];
    if (T_e_0[a]) {
      T_e_0[b] = T_a_b.Inverse() * *T_e_0[a];
    } else {
      T_e_0[a] = T_a_b * *T_e_0[b];
    }
    grew = true;
  }
  for (size_t e = 0; e < E; ++e) {
    if (!T_e_0[e]) {
      return FailedPreconditionError(fmt::format(
          "cam{} never shares the target with a camera connected to cam{} (at least {} frame sets with both seeing it are needed): "
          "record the target in its overlap with a neighbour",
          det.cameras[e], det.cameras[0], o.min_shared_views));
    }
  }
  // Frame sets for the joint adjustment: seen by two or more cameras first, then single views, evenly.
  std::vector<size_t> multi, single;
  for (size_t f = 0; f < F; ++f) {
    int n = 0;
    for (size_t e = 0; e < E; ++e) n += pose[e][f].has_value();
    if (n >= 2) multi.push_back(f);
    if (n == 1) single.push_back(f);
  }
  std::vector<size_t> frames;
  auto take = [&](const std::vector<size_t>& from, size_t count) {
    for (size_t j = 0; j < count && j < from.size(); ++j) frames.push_back(from[j * from.size() / std::min(count, from.size())]);
  };
  const size_t cap = static_cast<size_t>(o.max_frame_sets);
  take(multi, std::min(cap, multi.size()));
  if (frames.size() < cap) take(single, cap - frames.size());
  std::sort(frames.begin(), frames.end());

  // Parameters.
  std::vector<Eigen::VectorXd> k(E);
  for (size_t e = 0; e < E; ++e) k[e] = models[e]->params();
  std::vector<std::array<double, 7>> cam(E), tgt(F);
  for (size_t e = 0; e < E; ++e) cam[e] = ToBlock(*T_e_0[e]);
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  PoseManifold manifold;
  std::vector<int> residual_count(E, 0);
  for (size_t f : frames) {
    // The target in camera 0's frame from the first camera that sees it.
    for (size_t e = 0; e < E; ++e) {
      if (pose[e][f]) {
        tgt[f] = ToBlock(T_e_0[e]->Inverse() * *pose[e][f]);
        break;
      }
    }
    problem.AddParameterBlock(tgt[f].data(), 7, &manifold);
    for (size_t e = 0; e < E; ++e) {
      if (!pose[e][f]) continue;
      const TargetObservation& v = det.views[e][f];
      const SE3 T_e_t = *T_e_0[e] * FromBlock(tgt[f].data());
      OMNI_RETURN_IF_ERROR(WithMath(models[e]->type(), [&](auto math) -> Status {
        using Math = decltype(math);
        for (size_t j = 0; j < v.ids.size(); ++j) {
          Eigen::Vector2d uv;
          if (!ProjectOnly<Math>(k[e].data(), T_e_t * target.Point(v.ids[j]), &uv) || (uv - v.corners[j]).norm() > 10.0) continue;
          problem.AddResidualBlock(new RigCornerCost<Math>(target.Point(v.ids[j]), v.corners[j]), new ceres::HuberLoss(o.huber_px), k[e].data(),
                                   cam[e].data(), tgt[f].data());
          ++residual_count[e];
        }
        return Status::Ok();
      }));
    }
  }
  for (size_t e = 0; e < E; ++e) {
    if (residual_count[e] == 0) return FailedPreconditionError(fmt::format("cam{}: no target corners in the joint adjustment", det.cameras[e]));
    problem.SetManifold(cam[e].data(), &manifold);
    if (!o.refine_intrinsics) problem.SetParameterBlockConstant(k[e].data());
  }
  problem.SetParameterBlockConstant(cam[0].data());  // Camera 0 is the rig's frame.
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = o.threads;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.max_num_consecutive_invalid_steps = 60;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) return InternalError("joint adjustment failed: " + summary.message);

  // Results and per-camera errors.
  result.frame_sets_used = static_cast<int>(frames.size());
  result.camera_rms_px.assign(E, 0);
  result.camera_corners.assign(E, 0);
  double all2 = 0;
  int all = 0;
  for (size_t e = 0; e < E; ++e) {
    result.T_cam_cam0.push_back(FromBlock(cam[e].data()));
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> m, CameraModel::Create(models[e]->type(), k[e], models[e]->width(), models[e]->height()));
    double s2 = 0;
    int n = 0;
    for (size_t f : frames) {
      if (!pose[e][f]) continue;
      const SE3 T_e_t = result.T_cam_cam0[e] * FromBlock(tgt[f].data());
      const TargetObservation& v = det.views[e][f];
      for (size_t j = 0; j < v.ids.size(); ++j) {
        Eigen::Vector2d uv;
        if (!m->Project(T_e_t * target.Point(v.ids[j]), &uv)) continue;
        const double err = (uv - v.corners[j]).norm();
        if (err > 10.0) continue;  // As in the adjustment.
        s2 += err * err;
        ++n;
      }
    }
    result.camera_rms_px[e] = n ? std::sqrt(s2 / n) : 0;
    result.camera_corners[e] = n;
    all2 += s2;
    all += n;
    result.models.push_back(std::move(m));
  }
  result.rms_px = all ? std::sqrt(all2 / all) : 0;
  return result;
}

}  // namespace omni::calibration
