#include "omni/calibration/extrinsics.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <queue>
#include <set>
#include <tuple>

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

// Corners that the starting poses project farther off are not in the joint adjustment (a
// mismatched corner or a bad start), nor in its figures.
constexpr double kStartGatePx = 10.0;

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
  const double limit = 3.0 * Median(d, 0) + 1e-9;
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
  *rot_spread_deg = Median(dr, 0);
  *trans_spread_m = Median(dt, 0);
  return mean;
}

using ViewPoses = std::vector<std::vector<std::optional<SE3>>>;  // [camera entry][frame set]: T_cam_target.

// The target's pose in every view with enough corners that fits well.
ViewPoses TargetPoses(const CalibrationTarget& target, const RecordingDetections& det, const std::vector<const CameraModel*>& models, double max_view_rms_px) {
  const size_t E = det.cameras.size(), F = det.t_ns.size();
  ViewPoses pose(E, std::vector<std::optional<SE3>>(F));
  for (size_t e = 0; e < E; ++e) {
    for (size_t f = 0; f < F; ++f) {
      if (det.views[e][f].ids.size() < kMinPoseCorners) continue;
      double rms = 0;
      Result<SE3> T = EstimateTargetPose(target, det.views[e][f], *models[e], &rms);
      if (T.ok() && rms <= max_view_rms_px) pose[e][f] = *T;
    }
  }
  return pose;
}

// Links: relative poses T_a_b = T_a_target T_b_target^-1 wherever both see the target, their
// consensus per pair of entries that share at least min_shared views.
using LinkPoses = std::map<std::pair<size_t, size_t>, SE3>;
LinkPoses CameraLinks(const RecordingDetections& det, const ViewPoses& pose, int min_shared, std::vector<CameraLink>* links) {
  const size_t E = det.cameras.size();
  LinkPoses consensus;
  for (size_t a = 0; a < E; ++a) {
    for (size_t b = a + 1; b < E; ++b) {
      std::vector<SE3> rel;
      for (size_t f = 0; f < det.t_ns.size(); ++f) {
        if (pose[a][f] && pose[b][f]) rel.push_back(*pose[a][f] * pose[b][f]->Inverse());
      }
      if (static_cast<int>(rel.size()) < min_shared) continue;
      CameraLink link{det.cameras[a], det.cameras[b], static_cast<int>(rel.size()), 0, 0};
      consensus[{a, b}] = Consensus(rel, &link.rotation_spread_deg, &link.translation_spread_m);
      links->push_back(link);
    }
  }
  return consensus;
}

// A spanning tree from the first camera over the best-supported links (most shared views first):
// every entry's T_e_0, or which camera is not connected.
Result<std::vector<SE3>> SpanningTree(const RecordingDetections& det, const std::vector<CameraLink>& links, LinkPoses& consensus, int min_shared) {
  const size_t E = det.cameras.size();
  std::vector<std::optional<SE3>> T_e_0(E);
  T_e_0[0] = SE3();
  for (bool grew = true; grew;) {
    grew = false;
    int best = -1;
    const CameraLink* best_link = nullptr;
    for (const CameraLink& l : links) {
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
  std::vector<SE3> out;
  for (size_t e = 0; e < E; ++e) {
    if (!T_e_0[e]) {
      return FailedPreconditionError(
          fmt::format("cam{} never shares the target with a camera connected to cam{} (at least {} frame sets with both seeing it are needed): "
                      "record the target in its overlap with a neighbour",
                      det.cameras[e], det.cameras[0], min_shared));
    }
    out.push_back(*T_e_0[e]);
  }
  return out;
}

// Frame sets for the joint adjustment: seen by two or more cameras first, then single views,
// evenly, at most `cap`; in time order.
std::vector<size_t> SelectFrameSets(const ViewPoses& pose, size_t frame_sets, size_t cap) {
  std::vector<size_t> multi, single;
  for (size_t f = 0; f < frame_sets; ++f) {
    int n = 0;
    for (const auto& cam : pose) n += cam[f].has_value();
    if (n >= 2) multi.push_back(f);
    if (n == 1) single.push_back(f);
  }
  std::vector<size_t> frames;
  auto take = [&](const std::vector<size_t>& from, size_t count) {
    for (size_t j = 0; j < count && j < from.size(); ++j) frames.push_back(from[j * from.size() / std::min(count, from.size())]);
  };
  take(multi, std::min(cap, multi.size()));
  if (frames.size() < cap) take(single, cap - frames.size());
  std::sort(frames.begin(), frames.end());
  return frames;
}

// The joint adjustment: every entry's intrinsics and pose in camera 0's frame, the target's pose
// in every frame set used, a Huber-robust corner residual per corner within 10 px at the start.
class JointAdjustment {
 public:
  JointAdjustment(const CalibrationTarget& target, const RecordingDetections& det, const std::vector<const CameraModel*>& models, const ViewPoses& pose,
                  const std::vector<SE3>& T_e_0, std::vector<size_t> frames)
      : target_(target), det_(det), models_(models), pose_(pose), frames_(std::move(frames)), k_(models.size()), cam_(models.size()), tgt_(det.t_ns.size()) {
    for (size_t e = 0; e < models.size(); ++e) k_[e] = models[e]->params();
    for (size_t e = 0; e < models.size(); ++e) cam_[e] = ToBlock(T_e_0[e]);
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.enable_fast_removal = true;  // The outlier pass removes blocks.
    problem_ = std::make_unique<ceres::Problem>(po);
  }

  Status Build(const ExtrinsicsOptions& o, const std::vector<SE3>& T_e_0) {
    const size_t E = models_.size();
    std::vector<int> residual_count(E, 0);
    for (size_t f : frames_) {
      // The target in camera 0's frame from the first camera that sees it.
      for (size_t e = 0; e < E; ++e) {
        if (pose_[e][f]) {
          tgt_[f] = ToBlock(T_e_0[e].Inverse() * *pose_[e][f]);
          break;
        }
      }
      problem_->AddParameterBlock(tgt_[f].data(), 7, &manifold_);
      for (size_t e = 0; e < E; ++e) {
        if (!pose_[e][f]) continue;
        const TargetObservation& v = det_.views[e][f];
        const SE3 T_e_t = T_e_0[e] * FromBlock(tgt_[f].data());
        OMNI_RETURN_IF_ERROR(WithMath(models_[e]->type(), [&](auto math) -> Status {
          using Math = decltype(math);
          for (size_t j = 0; j < v.ids.size(); ++j) {
            Eigen::Vector2d uv;
            if (!ProjectOnly<Math>(k_[e].data(), T_e_t * target_.Point(v.ids[j]), &uv) || (uv - v.corners[j]).norm() > kStartGatePx) continue;
            corners_.push_back({AddCornerBlock<Math>(e, f, j, o.huber_px), e, f, j});
            ++residual_count[e];
          }
          return Status::Ok();
        }));
      }
    }
    for (size_t e = 0; e < E; ++e) {
      if (residual_count[e] == 0) return FailedPreconditionError(fmt::format("cam{}: no target corners in the joint adjustment", det_.cameras[e]));
      problem_->SetManifold(cam_[e].data(), &manifold_);
      if (!o.refine_intrinsics) problem_->SetParameterBlockConstant(k_[e].data());
    }
    problem_->SetParameterBlockConstant(cam_[0].data());  // Camera 0 is the rig's frame.
    return Status::Ok();
  }

  Status Solve(const ExtrinsicsOptions& o) {
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_SCHUR;
    so.max_num_iterations = o.max_iterations;
    so.num_threads = o.threads;
    so.function_tolerance = 1e-10;
    so.parameter_tolerance = 1e-10;
    so.max_num_consecutive_invalid_steps = 60;
    ceres::Solver::Summary summary;
    ceres::Solve(so, problem_.get(), &summary);
    if (!summary.IsSolutionUsable()) return InternalError("joint adjustment failed: " + summary.message);
    return Status::Ok();
  }

  // The corners' reprojection errors in the adjustment now.
  ErrorStats Errors() const {
    std::vector<double> e;
    for (const Corner& c : corners_) {
      if (c.id) e.push_back(Length(c.id));
    }
    return ErrorStatsOf(std::move(e));
  }

  // The outlier pass after the solve: the corners farther off than OutlierCornerLimit (of the
  // errors in the adjustment) left out, the solve again; then every corner of the start gate
  // judged again at the new solution (a corner the outliers pulled away comes back, one they hid
  // goes), until the set holds (at most 3 rounds). The count left out.
  Result<int> LeaveOutOutliers(const ExtrinsicsOptions& o) {
    for (int round = 0; round < 3; ++round) {
      std::vector<double> errors(corners_.size()), in;
      for (size_t i = 0; i < corners_.size(); ++i) {
        errors[i] = ErrorAtSolution(corners_[i]);
        if (corners_[i].id) in.push_back(errors[i]);
      }
      const double limit = OutlierCornerLimit(in, o.outlier_corner_px);
      bool changed = false;
      for (size_t i = 0; i < corners_.size(); ++i) {
        Corner& c = corners_[i];
        const bool keep = errors[i] <= limit;
        if (keep == (c.id != nullptr)) continue;
        changed = true;
        if (!keep) {
          problem_->RemoveResidualBlock(c.id);
          c.id = nullptr;
        } else {
          OMNI_RETURN_IF_ERROR(WithMath(models_[c.entry]->type(), [&](auto math) -> Status {
            c.id = AddCornerBlock<decltype(math)>(c.entry, c.frame, c.corner, o.huber_px);
            return Status::Ok();
          }));
        }
      }
      if (!changed) break;
      OMNI_RETURN_IF_ERROR(Solve(o));
    }
    return static_cast<int>(std::count_if(corners_.begin(), corners_.end(), [](const Corner& c) { return c.id == nullptr; }));
  }

  // The refined models and poses, each camera's reprojection rms over the corners within the start
  // gate (as in the adjustment) and not left out.
  Status Finish(ExtrinsicsResult* result) const {
    const size_t E = models_.size();
    std::set<std::tuple<size_t, size_t, size_t>> left_out;  // (entry, frame set, corner index).
    for (const Corner& c : corners_) {
      if (!c.id) left_out.insert({c.entry, c.frame, c.corner});
    }
    result->frame_sets_used = static_cast<int>(frames_.size());
    result->camera_rms_px.assign(E, 0);
    result->camera_corners.assign(E, 0);
    double all2 = 0;
    int all = 0;
    for (size_t e = 0; e < E; ++e) {
      result->T_cam_cam0.push_back(FromBlock(cam_[e].data()));
      OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> m, CameraModel::Create(models_[e]->type(), k_[e], models_[e]->width(), models_[e]->height()));
      double s2 = 0;
      int n = 0;
      for (size_t f : frames_) {
        if (!pose_[e][f]) continue;
        const SE3 T_e_t = result->T_cam_cam0[e] * FromBlock(tgt_[f].data());
        const TargetObservation& v = det_.views[e][f];
        for (size_t j = 0; j < v.ids.size(); ++j) {
          Eigen::Vector2d uv;
          if (!m->Project(T_e_t * target_.Point(v.ids[j]), &uv)) continue;
          const double err = (uv - v.corners[j]).norm();
          if (err > kStartGatePx || left_out.count({e, f, j})) continue;
          s2 += err * err;
          ++n;
        }
      }
      result->camera_rms_px[e] = n ? std::sqrt(s2 / n) : 0;
      result->camera_corners[e] = n;
      all2 += s2;
      all += n;
      result->models.push_back(std::move(m));
    }
    result->rms_px = all ? std::sqrt(all2 / all) : 0;
    return Status::Ok();
  }

 private:
  const CalibrationTarget& target_;
  const RecordingDetections& det_;
  const std::vector<const CameraModel*>& models_;
  const ViewPoses& pose_;
  struct Corner {
    ceres::ResidualBlockId id;  // nullptr: left out.
    size_t entry, frame, corner;
  };
  template <typename Math>
  ceres::ResidualBlockId AddCornerBlock(size_t e, size_t f, size_t j, double huber_px) {
    const TargetObservation& v = det_.views[e][f];
    return problem_->AddResidualBlock(new RigCornerCost<Math>(target_.Point(v.ids[j]), v.corners[j]), new ceres::HuberLoss(huber_px), k_[e].data(),
                                      cam_[e].data(), tgt_[f].data());
  }
  double Length(ceres::ResidualBlockId id) const {
    double r[2];
    problem_->EvaluateResidualBlock(id, false, nullptr, r, nullptr);
    return std::hypot(r[0], r[1]);
  }
  // A corner's error at the current parameters, in the adjustment or not (infinite where it does
  // not project).
  double ErrorAtSolution(const Corner& c) const {
    if (c.id) return Length(c.id);
    const TargetObservation& v = det_.views[c.entry][c.frame];
    const SE3 T_e_t = FromBlock(cam_[c.entry].data()) * FromBlock(tgt_[c.frame].data());
    double err = std::numeric_limits<double>::infinity();
    (void)WithMath(models_[c.entry]->type(), [&](auto math) -> Status {
      Eigen::Vector2d uv;
      if (ProjectOnly<decltype(math)>(k_[c.entry].data(), T_e_t * target_.Point(v.ids[c.corner]), &uv)) err = (uv - v.corners[c.corner]).norm();
      return Status::Ok();
    });
    return err;
  }
  const std::vector<size_t> frames_;
  std::vector<Corner> corners_;  // Every corner of the start gate.
  std::vector<Eigen::VectorXd> k_;
  std::vector<std::array<double, 7>> cam_, tgt_;
  PoseManifold manifold_;
  std::unique_ptr<ceres::Problem> problem_;  // After the manifold: destroyed first.
};

}  // namespace

Status ExtrinsicsOptions::Validate() const {
  if (max_frame_sets < 3 || min_shared_views < 1) return InvalidArgumentError("max_frame_sets >= 3 and min_shared_views >= 1");
  if (!(max_view_rms_px > 0) || !(huber_px > 0) || !(outlier_corner_px > 0)) {
    return InvalidArgumentError("max_view_rms_px, huber_px and outlier_corner_px must be positive");
  }
  if (max_iterations < 1 || threads < 1) return InvalidArgumentError("max_iterations and threads must be >= 1");
  return Status::Ok();
}

std::string ExtrinsicsResult::BriefReport() const {
  std::string s = fmt::format("joint adjustment: rms {:.3f} px over {} frame sets\n", rms_px, frame_sets_used);
  s += fmt::format("  corner errors before: {} px; after: {} px; {} outlier corners left out\n", before.Brief(3), after.Brief(3), outlier_corners);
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

Result<ExtrinsicsResult> CalibrateExtrinsics(const CalibrationTarget& target, const RecordingDetections& det, const std::vector<const CameraModel*>& models,
                                             const ExtrinsicsOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  const size_t E = det.cameras.size();
  if (models.size() != E) return InvalidArgumentError("one model per detected camera expected");
  if (E < 2) return FailedPreconditionError("extrinsics need at least two cameras");
  const ViewPoses pose = TargetPoses(target, det, models, o.max_view_rms_px);
  ExtrinsicsResult result;
  result.cameras = det.cameras;
  LinkPoses consensus = CameraLinks(det, pose, o.min_shared_views, &result.links);
  OMNI_ASSIGN_OR_RETURN(const std::vector<SE3> T_e_0, SpanningTree(det, result.links, consensus, o.min_shared_views));
  JointAdjustment adjustment(target, det, models, pose, T_e_0, SelectFrameSets(pose, det.t_ns.size(), static_cast<size_t>(o.max_frame_sets)));
  OMNI_RETURN_IF_ERROR(adjustment.Build(o, T_e_0));
  result.before = adjustment.Errors();
  OMNI_RETURN_IF_ERROR(adjustment.Solve(o));
  // The outlier pass after the solve: corners the joint adjustment cannot fit (the intrinsics'
  // pass saw each camera alone), then the solve again without them.
  OMNI_ASSIGN_OR_RETURN(result.outlier_corners, adjustment.LeaveOutOutliers(o));
  result.after = adjustment.Errors();
  OMNI_RETURN_IF_ERROR(adjustment.Finish(&result));
  return result;
}

}  // namespace omni::calibration
