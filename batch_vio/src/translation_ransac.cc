#include "translation_ransac.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace omni::vio::internal {

double EpipolarDistance(const Eigen::Vector3d& t, const Eigen::Vector3d& b0, const Eigen::Vector3d& b1) {
  const Eigen::Vector3d m = t.cross(b0);  // The plane's normal.
  const double norm = m.norm();
  if (norm < 1e-12) return 0.0;
  return std::asin(std::min(1.0, std::abs(m.dot(b1)) / (norm * b1.norm())));
}

namespace {

// The inliers of t and their count; with a zero t (a pure rotation) the tracks that agree with
// it: b1 within the threshold of b0.
int Score(const Eigen::Vector3d& t, const std::vector<Eigen::Vector3d>& b0, const std::vector<Eigen::Vector3d>& b1, double threshold,
          std::vector<uint8_t>* inliers) {
  int n = 0;
  inliers->resize(b0.size());
  for (size_t i = 0; i < b0.size(); ++i) {
    const double d = t.isZero() ? std::acos(std::clamp(b0[i].dot(b1[i]), -1.0, 1.0)) : EpipolarDistance(t, b0[i], b1[i]);
    (*inliers)[i] = d <= threshold;
    n += (*inliers)[i];
  }
  return n;
}

// The direction orthogonal to the inliers' plane normals in the least-squares sense (the
// smallest eigenvector of their scatter), signed like `near`.
Eigen::Vector3d Refit(const std::vector<Eigen::Vector3d>& normals, const std::vector<uint8_t>& inliers, const Eigen::Vector3d& near) {
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < normals.size(); ++i) {
    if (inliers[i]) S += normals[i] * normals[i].transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  Eigen::Vector3d t = es.eigenvectors().col(0);
  return t.dot(near) < 0 ? -t : t;
}

}  // namespace

TranslationRansacResult TranslationRansac(const std::vector<Eigen::Vector3d>& b0, const std::vector<Eigen::Vector3d>& b1, const TranslationRansacOptions& o) {
  TranslationRansacResult r;
  const size_t n = std::min(b0.size(), b1.size());
  r.inliers.assign(n, 1);
  if (n < 3) return r;
  std::vector<Eigen::Vector3d> normals(n);
  for (size_t i = 0; i < n; ++i) normals[i] = b0[i].cross(b1[i]);
  // The pure rotation first: where it holds every track (within the threshold) there is no
  // parallax to find a direction in.
  std::vector<uint8_t> in;
  int best = Score(Eigen::Vector3d::Zero(), b0, b1, o.threshold_rad, &in);
  if (best == static_cast<int>(n)) return r;
  best = -1;
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  int needed = o.max_iterations;
  for (int it = 0; it < needed && it < o.max_iterations; ++it) {
    ++r.iterations;
    const size_t i = pick(rng);
    size_t j = pick(rng);
    if (j == i) j = (j + 1) % n;
    const Eigen::Vector3d t = normals[i].cross(normals[j]);
    // Two tracks without parallax, or with planes too alike to meet in a well-defined line.
    if (t.norm() < 1e-6 * normals[i].norm() * normals[j].norm() || t.norm() < 1e-12) continue;
    const Eigen::Vector3d tu = t.normalized();
    const int count = Score(tu, b0, b1, o.threshold_rad, &in);
    if (count > best) {
      best = count, r.t = tu, r.inliers = in;
      const double w = static_cast<double>(count) / n;
      const double p_fail = 1.0 - w * w;
      needed = p_fail <= 0 ? 0 : static_cast<int>(std::ceil(std::log(1.0 - o.confidence) / std::log(p_fail)));
    }
  }
  if (best < 0) return r;  // No pair gave a direction: keep every track.
  // Refit on the inliers, and keep the refit where it holds as many.
  if (best >= 3) {
    const Eigen::Vector3d t = Refit(normals, r.inliers, r.t);
    const int count = Score(t, b0, b1, o.threshold_rad, &in);
    if (count >= best) r.t = t, r.inliers = in;
  }
  return r;
}

}  // namespace omni::vio::internal
