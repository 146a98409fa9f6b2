#include "omni/calibration/intrinsics.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "homography.h"
#include "omni/core/ceres_pose.h"
#include "omni/core/logging.h"
#include "reprojection.h"

namespace omni::calibration {
namespace {

// The median of no errors: infinite (nothing fits; no corner is an outlier of an empty set).
constexpr double kNone = std::numeric_limits<double>::infinity();

using camera_math::DomainLimits;
using internal::CornerCost;
using internal::FromBlock;
using internal::ProjectOnly;
using internal::ToBlock;
using internal::WithMath;

// A ray that another model projects to `uv`: fits one model to another (model conversion).
template <typename Math>
class RayCost : public ceres::SizedCostFunction<2, Math::kNumParams> {
 public:
  RayCost(const Eigen::Vector3d& ray, const Eigen::Vector2d& uv) : ray_(ray), uv_(uv) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, Math::kNumParams> J_k;
    if (!Math::Project(params[0], DomainLimits{}, ray_, &uv, static_cast<Eigen::Matrix<double, 2, 3>*>(nullptr),
                       jacobians && jacobians[0] ? &J_k : static_cast<decltype(&J_k)>(nullptr))) {
      return false;
    }
    Eigen::Map<Eigen::Vector2d> r(residuals);
    r = uv - uv_;
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 2, Math::kNumParams, Eigen::RowMajor>> Jk(jacobians[0]);
      Jk = J_k;
    }
    return true;
  }

 private:
  Eigen::Vector3d ray_;
  Eigen::Vector2d uv_;
};

// The pose of the target from corners unprojected to rays: in a virtual pinhole turned towards
// the rays' mean direction (so that a target at the edge of a fisheye's view works as well), a
// homography between the target plane and the normalized plane, decomposed as Zhang's method
// does with K = I.
bool PoseFromRays(const std::vector<Eigen::Vector3d>& plane, const std::vector<Eigen::Vector3d>& rays, SE3* T_cam_target) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& r : rays) mean += r;
  if (!(mean.norm() > 1e-6)) return false;
  const Eigen::Matrix3d R_virtual_cam = Eigen::Quaterniond::FromTwoVectors(mean.normalized(), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<Eigen::Vector2d> src, dst;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Eigen::Vector3d r = R_virtual_cam * rays[i];
    if (r.z() < 0.17) continue;  // Within 80 deg of the virtual axis (and not a zero ray).
    src.push_back(plane[i].head<2>());
    dst.push_back(r.hnormalized());
  }
  Eigen::Matrix3d H;
  if (src.size() < 6 || !internal::FitHomography(src, dst, &H)) return false;
  const double lambda = 1.0 / H.col(0).norm();
  Eigen::Vector3d r1 = lambda * H.col(0), r2 = lambda * H.col(1), t = lambda * H.col(2);
  if (t.z() < 0) r1 = -r1, r2 = -r2, t = -t;
  Eigen::Matrix3d R;
  R << r1, r2, r1.cross(r2);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) return false;
  const Eigen::Matrix3d R_cam_virtual = R_virtual_cam.transpose();
  *T_cam_target = SE3(Eigen::Quaterniond(R_cam_virtual * R), R_cam_virtual * t);
  return true;
}

// The pose of the target in one view from a camera model (its unprojected corners).
bool PoseFromModel(const CalibrationTarget& target, const TargetObservation& v, const CameraModel& model, SE3* T) {
  std::vector<Eigen::Vector3d> plane, rays;
  for (size_t j = 0; j < v.ids.size(); ++j) {
    Eigen::Vector3d ray;
    if (!model.Unproject(v.corners[j], &ray)) continue;
    plane.push_back(target.Point(v.ids[j]));
    rays.push_back(ray);
  }
  return PoseFromRays(plane, rays, T);
}

// Whether a view's corners span the target plane in both directions (a view of one row of corners
// does not determine a pose): the smaller spread of the points is at least half a tag.
bool SpansThePlane(const CalibrationTarget& target, const TargetObservation& v) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int id : v.ids) mean += target.Point(id).head<2>();
  mean /= static_cast<double>(v.ids.size());
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (int id : v.ids) {
    const Eigen::Vector2d d = target.Point(id).head<2>() - mean;
    C += d * d.transpose();
  }
  C /= static_cast<double>(v.ids.size());
  const double side = target.type == TargetType::kAprilGrid ? target.tag_size_m : std::min(target.row_spacing_m, target.col_spacing_m);
  const double smallest = 0.5 * (C.trace() - std::sqrt(std::pow(C(0, 0) - C(1, 1), 2) + 4 * C(0, 1) * C(0, 1)));
  return smallest >= 0.25 * side * side;
}

// Reprojection errors of one view under a model and pose; +inf where a corner does not project.
template <typename Math>
std::vector<double> ViewErrors(const CalibrationTarget& target, const TargetObservation& v, const double* k, const SE3& T) {
  std::vector<double> e;
  e.reserve(v.ids.size());
  for (size_t i = 0; i < v.ids.size(); ++i) {
    Eigen::Vector2d uv;
    e.push_back(ProjectOnly<Math>(k, T * target.Point(v.ids[i]), &uv) ? (uv - v.corners[i]).norm() : std::numeric_limits<double>::infinity());
  }
  return e;
}

// Over the corners that project (a corner the model cannot project has an infinite error).
double Rms(const std::vector<double>& e) {
  double s = 0;
  int n = 0;
  for (double x : e) {
    if (!std::isfinite(x)) continue;
    s += x * x;
    ++n;
  }
  return n == 0 ? std::numeric_limits<double>::infinity() : std::sqrt(s / n);
}

// Unit rays of a view's corners under MEI without distortion (xi, focal f, centre c); corners
// outside the model's domain get a zero ray (PoseFromRays skips them).
std::vector<Eigen::Vector3d> UnitSphereRays(const TargetObservation& v, double xi, double f, const Eigen::Vector2d& c) {
  std::vector<Eigen::Vector3d> rays;
  for (const Eigen::Vector2d& uv : v.corners) {
    const Eigen::Vector2d m = (uv - c) / f;
    const double r2 = m.squaredNorm();
    const double disc = 1.0 + (1.0 - xi * xi) * r2;
    if (disc < 0) {
      rays.push_back(Eigen::Vector3d::Zero());
      continue;
    }
    const double s = (xi + std::sqrt(disc)) / (1.0 + r2);
    rays.push_back(Eigen::Vector3d(s * m.x(), s * m.y(), s - xi).normalized());
  }
  return rays;
}

// The focal-length sweep of the header comment, for MEI with the given xi and no distortion:
// the median over the views of each view's best focal length (infinite when none fits).
double InitialMeiFocal(const CalibrationTarget& target, const CameraViews& cv, const std::vector<int>& use, double xi, const Eigen::Vector2d& centre) {
  std::vector<double> best_focals;
  const double diag = std::hypot(cv.width, cv.height);
  for (int i : use) {
    const TargetObservation& v = cv.views[i];
    std::vector<Eigen::Vector3d> plane;
    for (int id : v.ids) plane.push_back(target.Point(id));
    double best = std::numeric_limits<double>::infinity(), best_f = 0;
    for (double f = 0.03 * diag * (1 + xi); f < 0.8 * diag * (1 + xi); f *= 1.04) {
      SE3 T;
      if (!PoseFromRays(plane, UnitSphereRays(v, xi, f, centre), &T)) continue;
      const double k[9] = {xi, f, f, centre.x(), centre.y(), 0, 0, 0, 0};
      const double err = Median(ViewErrors<camera_math::MeiRadtanMath>(target, v, k, T), kNone);
      if (err < best) best = err, best_f = f;
    }
    if (best_f > 0) best_focals.push_back(best_f);
  }
  return Median(best_focals, kNone);
}

// Starting parameters of `type` from a MEI calibration [xi, fu, fv, pu, pv, ...]: MEI without
// distortion is the unified model, which EUCM is with alpha = xi / (1 + xi), beta = 1 and focal
// lengths f / (1 + xi), and DS with its xi = 0 and the same alpha; Kannala-Brandt and pinhole
// start from the focal length on the axis, f / (1 + xi), without distortion.
Eigen::VectorXd FromMei(CameraModelType type, const Eigen::VectorXd& mei) {
  if (type == CameraModelType::kMeiRadtan) return mei;
  const double xi = mei[0], s = 1.0 / (1.0 + xi), alpha = xi / (1.0 + xi);
  const double fu = mei[1] * s, fv = mei[2] * s, cu = mei[3], cv = mei[4];
  Eigen::VectorXd k(NumParams(type));
  switch (type) {
    case CameraModelType::kPinholeRadtan:
      k << fu, fv, cu, cv, 0, 0, 0, 0;
      break;
    case CameraModelType::kPinholeEquidistant:
      k << fu, fv, cu, cv, 0, 0, 0, 0;
      break;
    case CameraModelType::kDoubleSphere:
      k << 0.0, alpha, fu, fv, cu, cv;
      break;
    case CameraModelType::kExtendedUnified:
      k << alpha, 1.0, fu, fv, cu, cv;
      break;
    default:
      break;
  }
  return k;
}

// Fits `type`'s parameters to the projection of a MEI model over a grid of its image (the rays
// that the new model can represent: all for the fisheye models, within 70 deg of the axis for a
// pinhole).
Result<Eigen::VectorXd> ConvertModel(const CameraModel& mei, CameraModelType type, int threads) {
  Eigen::VectorXd k = FromMei(type, mei.params());
  Status st = WithMath(type, [&](auto math) -> Status {
    using Math = decltype(math);
    ceres::Problem problem;
    const double min_z = type == CameraModelType::kPinholeRadtan ? std::cos(70.0 * M_PI / 180) : -1.0;
    int n = 0;
    const int step = std::max(4, std::min(mei.width(), mei.height()) / 40);
    for (int y = 0; y < mei.height(); y += step) {
      for (int x = 0; x < mei.width(); x += step) {
        Eigen::Vector3d ray;
        Eigen::Vector2d p;
        const Eigen::Vector2d uv(x, y);
        // Rays that the starting parameters project, so that every residual evaluates.
        if (!mei.Unproject(uv, &ray) || ray.z() < min_z || !ProjectOnly<Math>(k.data(), ray, &p)) continue;
        problem.AddResidualBlock(new RayCost<Math>(ray, uv), nullptr, k.data());
        ++n;
      }
    }
    if (n < 20) return FailedPreconditionError(fmt::format("model conversion to {}: too few rays", ToString(type)));
    ceres::Solver::Options so;
    so.max_num_iterations = 200;
    so.max_num_consecutive_invalid_steps = 60;
    so.num_threads = threads;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    return Status::Ok();
  });
  if (!st.ok()) return st;
  return k;
}

}  // namespace

Status IntrinsicsOptions::Validate() const {
  if (model == CameraModelType::kCylindrical) return InvalidArgumentError("the cylindrical model is a virtual camera: nothing to calibrate");
  if (!(huber_px > 0)) return InvalidArgumentError("huber_px must be positive");
  if (min_corners < 6) return InvalidArgumentError("min_corners must be >= 6");
  if (max_views < 3) return InvalidArgumentError("max_views must be >= 3");
  if (!(drop_view_rms_px > 0) || !(drop_view_factor > 1)) return InvalidArgumentError("drop_view_rms_px > 0 and drop_view_factor > 1");
  if (max_iterations < 1 || threads < 1) return InvalidArgumentError("max_iterations and threads must be >= 1");
  if (!(outlier_corner_px > 0)) return InvalidArgumentError("outlier_corner_px must be positive");
  if (initial && initial->type() != model) return InvalidArgumentError("the initial intrinsics are of another model");
  return Status::Ok();
}

std::string IntrinsicsResult::BriefReport() const {
  return fmt::format(
      "{}: rms {:.3f} px over {} corners of {} views ({} dropped, {} outlier corners left out); final adjustment's corner errors before: {} px, "
      "after: {} px",
      model ? model->Summary() : std::string("none"), rms_px, corners, used_views, dropped_views, outlier_corners, before.Brief(3), after.Brief(3));
}

// One view's target pose T (and, unless hold_intrinsics, the intrinsics k) adjusted on its corners
// (Huber, 1 px), over the corners that project within max_start_error px of where they were seen.
template <typename Math>
Status SolveSingleView(const CalibrationTarget& target, const TargetObservation& v, Eigen::VectorXd* k, SE3* T, bool hold_intrinsics, double max_start_error,
                       int iterations) {
  std::array<double, 7> block = internal::ToBlock(*T);
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  PoseManifold manifold;
  problem.AddParameterBlock(block.data(), 7, &manifold);
  problem.AddParameterBlock(k->data(), static_cast<int>(k->size()));
  if (hold_intrinsics) problem.SetParameterBlockConstant(k->data());
  int n = 0;
  for (size_t j = 0; j < v.ids.size(); ++j) {
    Eigen::Vector2d uv;
    if (!ProjectOnly<Math>(k->data(), *T * target.Point(v.ids[j]), &uv) || (uv - v.corners[j]).norm() > max_start_error) continue;
    problem.AddResidualBlock(new CornerCost<Math>(target.Point(v.ids[j]), v.corners[j]), new ceres::HuberLoss(1.0), k->data(), block.data());
    ++n;
  }
  if (n < 6) return FailedPreconditionError("too few corners project near where they were seen");
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = iterations;
  so.max_num_consecutive_invalid_steps = 60;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) return InternalError("single-view adjustment failed: " + summary.message);
  *T = internal::FromBlock(block.data());
  return Status::Ok();
}

Result<SE3> EstimateTargetPose(const CalibrationTarget& target, const TargetObservation& v, const CameraModel& model, double* rms_px) {
  if (v.ids.size() < 6 || !SpansThePlane(target, v)) return FailedPreconditionError("the view's corners do not span the target");
  SE3 T;
  if (!PoseFromModel(target, v, model, &T)) return FailedPreconditionError("no pose from the view's corners");
  Eigen::VectorXd k = model.params();
  OMNI_RETURN_IF_ERROR(WithMath(model.type(), [&](auto math) -> Status {
    using Math = decltype(math);
    OMNI_RETURN_IF_ERROR(SolveSingleView<Math>(target, v, &k, &T, true, 0.1 * std::hypot(model.width(), model.height()), 30));
    if (rms_px) *rms_px = Rms(ViewErrors<Math>(target, v, k.data(), T));
    return Status::Ok();
  }));
  return T;
}

Result<SingleViewFit> FitSingleView(const CalibrationTarget& target, const TargetObservation& view, const CameraModel& start) {
  OMNI_ASSIGN_OR_RETURN(SE3 T, EstimateTargetPose(target, view, start));
  Eigen::VectorXd k = start.params();
  SingleViewFit fit;
  OMNI_RETURN_IF_ERROR(WithMath(start.type(), [&](auto math) -> Status {
    using Math = decltype(math);
    OMNI_RETURN_IF_ERROR(SolveSingleView<Math>(target, view, &k, &T, false, 20.0, 50));
    // Leave out the corners more than 3 px off, once, and adjust again.
    const std::vector<double> e = ViewErrors<Math>(target, view, k.data(), T);
    TargetObservation kept;
    for (size_t j = 0; j < view.ids.size(); ++j) {
      if (e[j] <= 3.0) {
        kept.ids.push_back(view.ids[j]);
        kept.corners.push_back(view.corners[j]);
      } else {
        ++fit.outlier_corners;
      }
    }
    if (fit.outlier_corners > 0) OMNI_RETURN_IF_ERROR(SolveSingleView<Math>(target, kept, &k, &T, false, 20.0, 50));
    fit.rms_px = Rms(ViewErrors<Math>(target, kept, k.data(), T));
    return Status::Ok();
  }));
  fit.T_cam_target = T;
  OMNI_ASSIGN_OR_RETURN(fit.model, CameraModel::Create(start.type(), k, start.width(), start.height()));
  return fit;
}

namespace {

// One camera's intrinsics, in steps: the views that can serve (and an evenly spread subsample),
// the multi-start over xi (no initial intrinsics given), rounds of per-view poses and joint
// adjustment in the staging model (MEI) and in the asked-for one, the result.
class IntrinsicsSolver {
 public:
  IntrinsicsSolver(const CalibrationTarget& target, const CameraViews& cv, const IntrinsicsOptions& o)
      : target_(target), cv_(cv), o_(o), poses_(cv.views.size()), max_start_error_(0.1 * std::hypot(cv.width, cv.height)) {}
  // Leaves out corners far off the fit (a junction the detector lost) and adjusts again.
  Status DropOutlierCorners(CameraModelType type);
  Status SelectViews();
  Status MultiStart();
  Status Solve();
  Result<IntrinsicsResult> Finish();

 private:
  Status Adjust(CameraModelType type, const std::vector<int>& active);
  Status Rounds(CameraModelType type, const std::vector<int>& use);

  const CalibrationTarget& target_;
  CameraViews cv_;  // A copy: outlier corners are taken out of it.
  const IntrinsicsOptions& o_;
  IntrinsicsResult result_;
  std::vector<int> use_;   // The views taking part (usable, subsampled).
  std::vector<int> kept_;  // Those the last round kept.
  Eigen::VectorXd k_;      // The current model's parameters.
  std::vector<SE3> poses_;
  const double max_start_error_;  // Corners the current model projects farther off are left out of an adjustment.
};

Status IntrinsicsSolver::SelectViews() {
  result_.views.resize(cv_.views.size());
  std::vector<int> usable;
  for (size_t i = 0; i < cv_.views.size(); ++i) {
    ViewFit& v = result_.views[i];
    v.t_ns = cv_.t_ns[i];
    v.corners = static_cast<int>(cv_.views[i].ids.size());
    if (v.corners < o_.min_corners) {
      v.why_not = cv_.views[i].empty() ? "no target" : fmt::format("{} corners (< {})", v.corners, o_.min_corners);
    } else if (!SpansThePlane(target_, cv_.views[i])) {
      v.why_not = "corners along one line of the target (no pose)";
    } else {
      usable.push_back(static_cast<int>(i));
    }
  }
  if (usable.size() < 3) {
    return FailedPreconditionError(fmt::format("{} views with at least {} target corners: at least 3 are needed", usable.size(), o_.min_corners));
  }
  if (static_cast<int>(usable.size()) <= o_.max_views) {
    use_ = usable;
    return Status::Ok();
  }
  // Evenly spread subsample.
  for (int j = 0; j < o_.max_views; ++j) use_.push_back(usable[static_cast<size_t>(j) * usable.size() / o_.max_views]);
  std::vector<bool> in(cv_.views.size(), false);
  for (int i : use_) in[i] = true;
  for (int i : usable) {
    if (!in[i]) result_.views[i].why_not = "not sampled";
  }
  return Status::Ok();
}

// One bundle adjustment over the views in `active` with `type`'s parameters k_.
Status IntrinsicsSolver::Adjust(CameraModelType type, const std::vector<int>& active) {
  return WithMath(type, [&](auto math) -> Status {
    using Math = decltype(math);
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    PoseManifold manifold;
    std::vector<std::array<double, 7>> blocks(cv_.views.size());
    int residuals = 0;
    for (int i : active) {
      blocks[i] = ToBlock(poses_[i]);
      problem.AddParameterBlock(blocks[i].data(), 7, &manifold);
      const TargetObservation& v = cv_.views[i];
      for (size_t j = 0; j < v.ids.size(); ++j) {
        // Only corners that the current model projects near where they were seen: a pinhole
        // cannot see behind itself, and a corner near the edge of a model's domain (a poor first
        // pose) has Jacobians so large that they stall the whole adjustment.
        Eigen::Vector2d uv;
        if (!ProjectOnly<Math>(k_.data(), poses_[i] * target_.Point(v.ids[j]), &uv) || !((uv - v.corners[j]).norm() < max_start_error_)) continue;
        problem.AddResidualBlock(new CornerCost<Math>(target_.Point(v.ids[j]), v.corners[j]), new ceres::HuberLoss(o_.huber_px), k_.data(), blocks[i].data());
        ++residuals;
      }
    }
    if (residuals < 3 * Math::kNumParams) return FailedPreconditionError("too few target corners for the intrinsics");
    // No bounds: Ceres' projection of LM steps onto bounds stalls the solve where the first step
    // leaves them; the model's own checks (CameraModel::Create) judge the result.
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_SCHUR;
    so.max_num_iterations = o_.max_iterations;
    so.num_threads = o_.threads;
    so.function_tolerance = 1e-10;
    // A step that moves a corner out of the model's valid domain fails to evaluate; let the trust
    // region shrink until steps stay inside (Ceres gives up after 5 by default).
    so.max_num_consecutive_invalid_steps = 60;
    so.parameter_tolerance = 1e-10;
    // The corners' errors at the start and at the end (the last adjustment's are the result's).
    const auto errors = [&] {
      std::vector<double> all;
      for (int i : active) {
        for (double e : ViewErrors<Math>(target_, cv_.views[i], k_.data(), poses_[i])) {
          if (std::isfinite(e)) all.push_back(e);
        }
      }
      return ErrorStatsOf(std::move(all));
    };
    result_.before = errors();
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    result_.iterations += static_cast<int>(summary.iterations.size());
    if (!summary.IsSolutionUsable()) return InternalError("intrinsics adjustment failed: " + summary.message);
    for (int i : active) {
      poses_[i] = FromBlock(blocks[i].data());
      result_.views[i].rms_px = Rms(ViewErrors<Math>(target_, cv_.views[i], k_.data(), poses_[i]));
    }
    result_.after = errors();
    return Status::Ok();
  });
}

// Rounds of: every view's target pose under the current intrinsics (refined on its own), the
// views that fit (within drop_view_factor of the median, or drop_view_rms_px) adjusted jointly;
// until the set of views stops changing. A view whose pose the first guess could not start, or
// that converged to a wrong minimum, starts well in a later round.
Status IntrinsicsSolver::Rounds(CameraModelType type, const std::vector<int>& use) {
  std::vector<int> previous;
  for (int round = 0; round < 4; ++round) {
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> current, CameraModel::Create(type, k_, cv_.width, cv_.height));
    std::vector<double> rms(cv_.views.size(), std::numeric_limits<double>::infinity());
    std::vector<double> finite;
    for (int i : use) {
      Result<SE3> T = EstimateTargetPose(target_, cv_.views[i], *current, &rms[i]);
      if (!T.ok()) {
        rms[i] = std::numeric_limits<double>::infinity();
        continue;
      }
      poses_[i] = *T;
      if (std::isfinite(rms[i])) finite.push_back(rms[i]);
    }
    const double median = Median(finite, kNone);
    const double limit = std::max(o_.drop_view_rms_px, o_.drop_view_factor * median);
    kept_.clear();
    for (int i : use) {
      if (rms[i] <= limit) {
        kept_.push_back(i);
        result_.views[i].why_not.clear();
      } else {
        result_.views[i].rms_px = rms[i];
        result_.views[i].why_not = std::isfinite(rms[i]) ? fmt::format("rms {:.2f} px (median {:.2f})", rms[i], median) : "no target pose";
      }
    }
    if (kept_.size() < 3) return FailedPreconditionError(fmt::format("{} views fit the intrinsics: at least 3 are needed", kept_.size()));
    if (kept_ == previous) break;
    OMNI_RETURN_IF_ERROR(Adjust(type, kept_));
    previous = kept_;
  }
  return Status::Ok();
}

// Without initial intrinsics: on a subsample of the views, the focal sweep and a first adjustment
// from xi = 1, 1.5, 2 and 3 (MEI has long valleys between xi, the focal length and k2: one start
// can stop in a local minimum when the views do not cover the field of view evenly); the best fit
// goes on.
Status IntrinsicsSolver::MultiStart() {
  std::vector<int> probe;
  const size_t n_probe = std::min<size_t>(use_.size(), 40);
  for (size_t j = 0; j < n_probe; ++j) probe.push_back(use_[j * use_.size() / n_probe]);
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_k;
  const Eigen::Vector2d centre((cv_.width - 1) / 2.0, (cv_.height - 1) / 2.0);
  for (double xi0 : {1.0, 1.5, 2.0, 3.0}) {
    const double focal = InitialMeiFocal(target_, cv_, probe, xi0, centre);
    if (!std::isfinite(focal)) continue;
    k_ = Eigen::VectorXd(9);
    k_ << xi0, focal, focal, centre.x(), centre.y(), 0, 0, 0, 0;
    if (!Rounds(CameraModelType::kMeiRadtan, probe).ok()) continue;
    // Scored by the median view rms over the probe (views stuck in a wrong pose do not decide).
    std::vector<double> view_rms;
    for (int i : probe) view_rms.push_back(result_.views[i].why_not.empty() ? result_.views[i].rms_px : std::numeric_limits<double>::infinity());
    const double score = Median(view_rms, kNone);
    if (score < best) best = score, best_k = k_, result_.initial_focal_px = focal;
  }
  if (!std::isfinite(best)) return FailedPreconditionError("intrinsics initialisation: no focal length explains the views");
  k_ = best_k;
  return Status::Ok();
}

// MEI first (from the multi-start or the given intrinsics), then the asked-for model from it.
Status IntrinsicsSolver::Solve() {
  CameraModelType stage_model = CameraModelType::kMeiRadtan;
  if (o_.initial) {
    stage_model = o_.initial->type();
    k_ = o_.initial->params();
  } else {
    OMNI_RETURN_IF_ERROR(MultiStart());
  }
  OMNI_RETURN_IF_ERROR(Rounds(stage_model, use_));
  OMNI_RETURN_IF_ERROR(DropOutlierCorners(stage_model));
  if (stage_model != o_.model) {
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> staged, CameraModel::Create(stage_model, k_, cv_.width, cv_.height));
    OMNI_ASSIGN_OR_RETURN(k_, ConvertModel(*staged, o_.model, o_.threads));
    OMNI_RETURN_IF_ERROR(Rounds(o_.model, use_));
  }
  return Status::Ok();
}

// A corner more than max(outlier_corner_px, 6 x the median corner error) from where the fit puts
// it is not the junction the target has there (seen: 4.2 px off on a grazing view at the image's
// top, against a median of 0.03 px; repeated over the 40 views the rig stood still it doubled
// the camera's rms). Those corners are listed per view and left out; the rounds run again.
Status IntrinsicsSolver::DropOutlierCorners(CameraModelType type) {
  std::vector<std::vector<double>> errors(cv_.views.size());
  std::vector<double> all;
  OMNI_RETURN_IF_ERROR(WithMath(type, [&](auto math) -> Status {
    using Math = decltype(math);
    for (int i : kept_) {
      errors[i] = ViewErrors<Math>(target_, cv_.views[i], k_.data(), poses_[i]);
      all.insert(all.end(), errors[i].begin(), errors[i].end());
    }
    return Status::Ok();
  }));
  const double limit = OutlierCornerLimit(std::move(all), o_.outlier_corner_px);
  int dropped = 0;
  for (int i : kept_) {
    TargetObservation& v = cv_.views[i];
    auto inlier = [&](size_t j) { return !(errors[i][j] > limit && std::isfinite(errors[i][j])); };
    int here = 0;
    for (size_t j = 0; j < v.ids.size(); ++j) {
      if (!inlier(j)) result_.views[i].outlier_ids.push_back(v.ids[j]), ++here;
    }
    if (here > 0) v = v.Filtered(inlier);
    dropped += here;
  }
  result_.outlier_corners += dropped;
  if (dropped == 0) return Status::Ok();
  return Rounds(type, use_);
}

Result<IntrinsicsResult> IntrinsicsSolver::Finish() {
  for (int i : use_) result_.dropped_views += !result_.views[i].why_not.empty() && result_.views[i].why_not.rfind("rms", 0) == 0;
  OMNI_ASSIGN_OR_RETURN(result_.model, CameraModel::Create(o_.model, k_, cv_.width, cv_.height));
  double sum2 = 0;
  int n = 0;
  OMNI_RETURN_IF_ERROR(WithMath(o_.model, [&](auto math) -> Status {
    using Math = decltype(math);
    for (int i : kept_) {
      for (double e : ViewErrors<Math>(target_, cv_.views[i], k_.data(), poses_[i])) {
        if (!std::isfinite(e)) continue;
        sum2 += e * e;
        ++n;
      }
    }
    return Status::Ok();
  }));
  for (int i : kept_) {
    result_.views[i].used = true;
    result_.views[i].T_cam_target = poses_[i];
  }
  result_.used_views = static_cast<int>(kept_.size());
  result_.corners = n;
  result_.rms_px = n ? std::sqrt(sum2 / n) : 0.0;
  return std::move(result_);
}

}  // namespace

double OutlierCornerLimit(std::vector<double> errors, double min_px) { return std::max(min_px, 6 * Median(std::move(errors), kNone)); }

Result<IntrinsicsResult> CalibrateIntrinsics(const CalibrationTarget& target, const CameraViews& cv, const IntrinsicsOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_RETURN_IF_ERROR(target.Validate());
  if (cv.width <= 0 || cv.height <= 0) return InvalidArgumentError("camera image size unknown");
  if (cv.t_ns.size() != cv.views.size()) return InvalidArgumentError("one stamp per view expected");
  IntrinsicsSolver solver(target, cv, o);
  OMNI_RETURN_IF_ERROR(solver.SelectViews());
  OMNI_RETURN_IF_ERROR(solver.Solve());
  return solver.Finish();
}

}  // namespace omni::calibration
