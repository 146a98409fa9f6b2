#include "omni/evaluation/trajectory_metrics.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "omni/core/time.h"

namespace omni::evaluation {

Result<Association> Associate(const std::vector<StampedPose>& ref, const std::vector<StampedPose>& est, const AssociationOptions& options) {
  if (ref.empty() || est.empty()) return InvalidArgumentError("cannot associate an empty trajectory");
  if (!(options.max_diff_s >= 0)) return InvalidArgumentError("t_max_diff must be >= 0");
  const int64_t max_diff = SecondsToNs(options.max_diff_s);
  const int64_t offset = SecondsToNs(options.offset_s);
  // evo: iterate over the shorter trajectory; the offset applies to the estimate's stamps.
  const bool est_longer = est.size() > ref.size();
  const std::vector<StampedPose>& shorter = est_longer ? ref : est;
  const std::vector<StampedPose>& longer = est_longer ? est : ref;
  const int64_t longer_offset = est_longer ? offset : 0;
  const int64_t shorter_offset = est_longer ? 0 : offset;
  // evo takes argmin |t_long - t| over all stamps of the longer trajectory, the first index among
  // equal differences; files are kept in their order (repeated and out-of-order stamps included).
  // The same choice in O(log n): the longer's indices sorted stably by stamp, and per stamp group
  // its first (lowest) index.
  // A longer trajectory already in strictly increasing stamps (what most files are) is its own
  // order: no index, no copies.
  bool increasing = true;
  for (size_t k = 1; k < longer.size() && increasing; ++k) increasing = longer[k].t_ns > longer[k - 1].t_ns;
  std::vector<size_t> order, group_first;
  std::vector<int64_t> sorted_t;  // The stamps in that order, contiguous for the searches.
  if (!increasing) {
    order.resize(longer.size());
    std::iota(order.begin(), order.end(), size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](size_t i, size_t j) { return longer[i].t_ns < longer[j].t_ns; });
    group_first.resize(order.size());
    sorted_t.resize(order.size());
    for (size_t k = 0; k < order.size(); ++k) {
      sorted_t[k] = longer[order[k]].t_ns;
      group_first[k] = k > 0 && sorted_t[k] == sorted_t[k - 1] ? group_first[k - 1] : k;
    }
  }
  // The first stamp at or after `key`, as a position in the sorted order; the file index of the
  // first pose of the stamp group at a position.
  auto lower = [&](int64_t key) -> size_t {
    if (!increasing) return static_cast<size_t>(std::lower_bound(sorted_t.begin(), sorted_t.end(), key) - sorted_t.begin());
    return static_cast<size_t>(std::partition_point(longer.begin(), longer.end(), [&](const StampedPose& p) { return p.t_ns < key; }) - longer.begin());
  };
  auto first_at = [&](size_t k) { return increasing ? k : order[group_first[k]]; };
  // evo computes in double seconds: the stamps as Python reads them from the text (correctly
  // rounded), the offset added to the longer's. Exact nanoseconds decide, but where two differences
  // are within a microsecond of each other (or of max_diff) rounding may order them otherwise, and
  // evo's own arithmetic is followed, so that the same pairs come out.
  constexpr int64_t kEvoFloatMargin = 1000;
  const double offset_long_s = est_longer ? options.offset_s : -options.offset_s;
  auto evo_seconds = [](int64_t t_ns) { return std::strtod(FormatNsAsSeconds(t_ns).c_str(), nullptr); };
  auto EvoDiff = [&](const StampedPose& l, const StampedPose& s) { return std::abs((evo_seconds(l.t_ns) + offset_long_s) - evo_seconds(s.t_ns)); };
  Association a;
  a.ref.reserve(shorter.size());
  a.est.reserve(shorter.size());
  for (const StampedPose& s : shorter) {
    const int64_t key = s.t_ns + shorter_offset - longer_offset;  // In the longer's own stamps.
    const size_t above = lower(key);
    // The nearest stamp below and the nearest above, each the first of its group in file order.
    size_t cand[2] = {0, 0};
    int n = 0;
    if (above < longer.size()) cand[n++] = first_at(above);
    if (above > 0) cand[n++] = first_at(above - 1);
    if (n == 0) break;  // An empty longer trajectory: nothing to pair with.
    auto diff = [&](size_t i) { return std::llabs(longer[i].t_ns - key); };
    size_t best = cand[0];
    if (n == 2) {
      const int64_t d0 = diff(cand[0]), d1 = diff(cand[1]);
      if (std::llabs(d0 - d1) < kEvoFloatMargin) {
        // Within a microsecond of a tie evo's doubles decide (a tie goes to the first in file order).
        const double e0 = EvoDiff(longer[cand[0]], s), e1 = EvoDiff(longer[cand[1]], s);
        best = e0 < e1 || (e0 == e1 && cand[0] < cand[1]) ? cand[0] : cand[1];
      } else {
        best = d0 < d1 ? cand[0] : cand[1];
      }
    }
    const int64_t best_diff = diff(best);
    const bool within = std::llabs(best_diff - max_diff) < kEvoFloatMargin ? EvoDiff(longer[best], s) <= options.max_diff_s : best_diff <= max_diff;
    if (within) {
      a.ref.push_back(est_longer ? s : longer[best]);
      a.est.push_back(est_longer ? longer[best] : s);
    }
  }
  if (a.ref.empty()) {
    return InvalidArgumentError(fmt::format("no pose pairs within {} s: reference spans {} .. {} s, estimate {} .. {} s (offset {} s); no time overlap?",
                                            options.max_diff_s, FormatNsAsSeconds(ref.front().t_ns), FormatNsAsSeconds(ref.back().t_ns),
                                            FormatNsAsSeconds(est.front().t_ns), FormatNsAsSeconds(est.back().t_ns), options.offset_s));
  }
  return a;
}

const char* ToString(Alignment a) {
  switch (a) {
    case Alignment::kNone:
      return "none";
    case Alignment::kSE3:
      return "se3";
    case Alignment::kSim3:
      return "sim3";
    case Alignment::kPosYaw:
      return "posyaw";
    case Alignment::kOrigin:
      return "origin";
  }
  return "?";
}

Result<Alignment> AlignmentFromString(std::string_view name) {
  for (Alignment a : {Alignment::kNone, Alignment::kSE3, Alignment::kSim3, Alignment::kPosYaw, Alignment::kOrigin}) {
    if (name == ToString(a)) return a;
  }
  return InvalidArgumentError("unknown alignment '" + std::string(name) + "' (none, se3, sim3, posyaw, origin)");
}

Result<AlignmentResult> Align(const Association& a, Alignment method, int n_to_align) {
  AlignmentResult r;
  const size_t n = n_to_align > 0 ? std::min<size_t>(n_to_align, a.ref.size()) : a.ref.size();
  if (method == Alignment::kNone) return r;
  if (method == Alignment::kOrigin) {
    r.T_ref_est = a.ref.front().pose * a.est.front().pose.Inverse();
    return r;
  }
  if (n < 2 || (method != Alignment::kPosYaw && n < 3)) {
    return InvalidArgumentError(fmt::format("{} alignment needs at least 3 pose pairs, got {}", ToString(method), n));
  }
  Eigen::Vector3d mx = Eigen::Vector3d::Zero(), my = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mx += a.est[i].pose.translation();
    my += a.ref[i].pose.translation();
  }
  mx /= n;
  my /= n;
  if (method == Alignment::kPosYaw) {
    double num = 0, den = 0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d x = a.est[i].pose.translation() - mx, y = a.ref[i].pose.translation() - my;
      num += x.x() * y.y() - x.y() * y.x();
      den += x.x() * y.x() + x.y() * y.y();
    }
    const Eigen::Matrix3d R = Eigen::AngleAxisd(std::atan2(num, den), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    r.T_ref_est = SE3(R, my - R * mx);
    return r;
  }
  // Umeyama: cov = 1/n sum (y - my)(x - mx)^T = U D V^T, R = U S V^T, c = tr(D S) / sigma_x^2.
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double sigma_x = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d x = a.est[i].pose.translation() - mx, y = a.ref[i].pose.translation() - my;
    cov += y * x.transpose();
    sigma_x += x.squaredNorm();
  }
  cov /= n;
  sigma_x /= n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();
  if (method == Alignment::kSim3) {
    if (!(sigma_x > 0)) return InvalidArgumentError("sim3 alignment: the estimate's positions do not spread");
    r.scale = (svd.singularValues().asDiagonal() * S).trace() / sigma_x;
  }
  r.T_ref_est = SE3(R, my - r.scale * R * mx);
  return r;
}

AlignmentCheck CheckAlignment(const Association& a, Alignment method, const AlignmentResult& alignment, double rmse_m, int n_to_align) {
  AlignmentCheck c;
  const size_t n = n_to_align > 0 ? std::min<size_t>(n_to_align, a.ref.size()) : a.ref.size();
  if (n == 0 || method == Alignment::kNone || method == Alignment::kOrigin) return c;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) mean += a.ref[i].pose.translation();
  mean /= n;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = a.ref[i].pose.translation() - mean;
    cov += p * p.transpose();
  }
  cov /= n;
  c.extent_m = std::sqrt(std::max(0.0, cov.trace()));
  if (method == Alignment::kPosYaw) {
    // Only the yaw is fitted: its lever is the horizontal spread about the vertical axis.
    c.weak_axis = Eigen::Vector3d::UnitZ();
    c.lever_m = std::sqrt(std::max(0.0, cov(0, 0) + cov(1, 1)));
  } else {
    // The mean squared distance from an axis u through the centroid is u^T (tr(C) I - C) u: the
    // shortest lever is about the eigenvector of C's largest eigenvalue (the path's main direction).
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    c.weak_axis = eig.eigenvectors().col(2);
    c.lever_m = std::sqrt(std::max(0.0, eig.eigenvalues()(0) + eig.eigenvalues()(1)));
    const Eigen::Vector3d z = alignment.T_ref_est.so3().matrix().col(2);
    c.tilt_deg = std::acos(std::clamp(z.z(), -1.0, 1.0)) * 180.0 / M_PI;
  }
  c.sensitivity_deg = c.lever_m > 0 ? std::atan2(rmse_m, c.lever_m) * 180.0 / M_PI : 90.0;
  return c;
}

void ApplyAlignmentTo(std::vector<StampedPose>* est, const AlignmentResult& al) {
  for (StampedPose& p : *est) p.pose = al.T_ref_est * SE3(p.pose.so3(), al.scale * p.pose.translation());
}

std::vector<StampedPose> ApplyAlignment(const std::vector<StampedPose>& est, const AlignmentResult& al) {
  std::vector<StampedPose> out = est;
  ApplyAlignmentTo(&out, al);
  return out;
}

ErrorStatistics ComputeStatistics(const std::vector<double>& e) {
  ErrorStatistics s;
  s.n = e.size();
  if (e.empty()) return s;
  double sum = 0, sse = 0;
  for (double x : e) {
    sum += x;
    sse += x * x;
  }
  s.sse = sse;
  s.mean = sum / e.size();
  s.rmse = std::sqrt(sse / e.size());
  double var = 0;
  for (double x : e) var += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(var / e.size());
  const auto [lo, hi] = std::minmax_element(e.begin(), e.end());
  s.min = *lo;
  s.max = *hi;
  std::vector<double> v = e;  // The median by selection: the middle one, and for an even count the largest below it.
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  s.median = v.size() % 2 ? v[m] : 0.5 * (*std::max_element(v.begin(), v.begin() + m) + v[m]);
  return s;
}

namespace {

void AddError(const SE3& E, int64_t t, TrajectoryErrors* out) {
  out->t_ns.push_back(t);
  out->translation_m.push_back(E.translation().norm());
  out->rotation_deg.push_back(LogSO3(E.so3()).norm() * 180.0 / M_PI);
  out->full.push_back((E.Matrix() - Eigen::Matrix4d::Identity()).norm());
}

}  // namespace

TrajectoryErrors ComputeApe(const Association& a) {
  TrajectoryErrors e;
  for (size_t i = 0; i < a.ref.size(); ++i) AddError(a.ref[i].pose.Inverse() * a.est[i].pose, a.ref[i].t_ns, &e);
  return e;
}

const char* ToString(DeltaUnit u) {
  switch (u) {
    case DeltaUnit::kFrames:
      return "frames";
    case DeltaUnit::kMeters:
      return "m";
    case DeltaUnit::kSeconds:
      return "s";
  }
  return "?";
}

Result<DeltaUnit> DeltaUnitFromString(std::string_view name) {
  if (name == "frames" || name == "f") return DeltaUnit::kFrames;
  if (name == "m") return DeltaUnit::kMeters;
  if (name == "s") return DeltaUnit::kSeconds;
  return InvalidArgumentError("unknown delta unit '" + std::string(name) + "' (frames, m or s)");
}

Result<std::vector<std::pair<size_t, size_t>>> RpePairs(const std::vector<StampedPose>& est, double delta, DeltaUnit unit) {
  if (!(delta > 0)) return InvalidArgumentError("RPE delta must be positive");
  std::vector<std::pair<size_t, size_t>> pairs;
  if (unit == DeltaUnit::kFrames) {
    const size_t d = static_cast<size_t>(delta);
    if (static_cast<double>(d) != delta) return InvalidArgumentError("RPE delta in frames must be an integer");
    for (size_t i = 0; i + d < est.size(); i += d) pairs.emplace_back(i, i + d);
  } else {
    std::vector<size_t> ids;
    double acc = 0;
    for (size_t i = 1; i < est.size(); ++i) {
      acc += unit == DeltaUnit::kMeters ? (est[i].pose.translation() - est[i - 1].pose.translation()).norm() : NsToSeconds(est[i].t_ns - est[i - 1].t_ns);
      if (acc >= delta) {
        ids.push_back(i);
        acc = 0;
      }
    }
    for (size_t k = 0; k + 1 < ids.size(); ++k) pairs.emplace_back(ids[k], ids[k + 1]);
  }
  if (pairs.empty()) {
    if (unit == DeltaUnit::kFrames) {
      return InvalidArgumentError(fmt::format("no RPE pairs: the estimate has {} associated poses, so --delta can be at most {} frames, not {}", est.size(),
                                              est.empty() ? 0 : est.size() - 1, delta));
    }
    // A pair spans delta from one index to the next, and the first index is already delta along:
    // pairing needs twice delta of trajectory.
    double span = 0;
    for (size_t i = 1; i < est.size(); ++i) {
      span += unit == DeltaUnit::kMeters ? (est[i].pose.translation() - est[i - 1].pose.translation()).norm() : NsToSeconds(est[i].t_ns - est[i - 1].t_ns);
    }
    return InvalidArgumentError(
        fmt::format("no RPE pairs: the estimate spans {:.3g} {} (its associated poses) and a pair needs twice the delta ({} {}) of it: use --delta {:.3g} or "
                    "less",
                    span, ToString(unit), delta, ToString(unit), span / 2));
  }
  return pairs;
}

TrajectoryErrors ComputeRpe(const Association& a, const std::vector<std::pair<size_t, size_t>>& pairs) {
  TrajectoryErrors e;
  for (const auto& [i, j] : pairs) {
    const SE3 Q = a.ref[i].pose.Inverse() * a.ref[j].pose;
    const SE3 P = a.est[i].pose.Inverse() * a.est[j].pose;
    AddError(Q.Inverse() * P, a.ref[j].t_ns, &e);
  }
  return e;
}

double PathLength(const std::vector<StampedPose>& poses) {
  double len = 0;
  for (size_t i = 1; i < poses.size(); ++i) len += (poses[i].pose.translation() - poses[i - 1].pose.translation()).norm();
  return len;
}

std::vector<DriftSegment> ComputeDrift(const Association& a, const std::vector<double>& lengths_m) {
  std::vector<double> dist(a.ref.size(), 0.0);
  for (size_t i = 1; i < a.ref.size(); ++i) {
    dist[i] = dist[i - 1] + (a.ref[i].pose.translation() - a.ref[i - 1].pose.translation()).norm();
  }
  // The translation error of segment i..j is |Q^-1 P| for Q = ref_i^-1 ref_j, P = est_i^-1 est_j, and
  // as Q's rotation does not change a length: |R_est_i^T (t_est_j - t_est_i) - R_ref_i^T (t_ref_j - t_ref_i)|.
  std::vector<DriftSegment> out;
  for (double L : lengths_m) {
    DriftSegment seg;
    seg.length_m = L;
    double sum = 0, sq = 0;
    size_t j = 0;
    for (size_t i = 0; i < a.ref.size(); ++i) {
      j = std::max(j, i);
      // Relative slack of 1e-9: summed distances carry rounding (a 5 m segment must not need 5.1 m).
      while (j < a.ref.size() && dist[j] - dist[i] < L * (1 - 1e-9)) ++j;
      if (j >= a.ref.size()) break;
      const Eigen::Vector3d q = a.ref[i].pose.so3().conjugate() * (a.ref[j].pose.translation() - a.ref[i].pose.translation());
      const Eigen::Vector3d p = a.est[i].pose.so3().conjugate() * (a.est[j].pose.translation() - a.est[i].pose.translation());
      const double pct = (p - q).norm() / L * 100.0;
      sum += pct;
      sq += pct * pct;
      ++seg.count;
    }
    if (seg.count > 0) {
      seg.mean_percent = sum / seg.count;
      seg.rmse_percent = std::sqrt(sq / seg.count);
    }
    out.push_back(seg);
  }
  return out;
}

}  // namespace omni::evaluation
