#pragma once
// Outlier rejection between two views whose relative rotation is known (the gyro's, between two
// keyframes): only the translation's direction t is left to find. A track with bearings b0 (the
// first view's, turned into the second view's frame) and b1 is consistent with t where b1 lies in
// the epipolar plane spanned by t and b0; two tracks' planes meet in t (t = n0 x n1, with
// n = b0 x b1 each plane's normal). RANSAC over such pairs, the winner refitted to its inliers
// (the direction closest to orthogonal to all their normals). Against the five-point essential
// matrix (OpenCV's findEssentialMat, which also solves for the rotation) it needs no polynomial
// solve and two tracks per sample instead of five.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace omni::vio::internal {

struct TranslationRansacOptions {
  double threshold_rad = 0.01;  // A track's largest distance from its epipolar plane (angle).
  double confidence = 0.999;    // That one sample of inliers only was drawn.
  int max_iterations = 200;
  uint64_t seed = 1;  // Deterministic: the same input gives the same inliers.
};

struct TranslationRansacResult {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  // Unit, or zero where the views are a pure rotation apart (every track agrees).
  std::vector<uint8_t> inliers;                 // Per track.
  int iterations = 0;
};

// b0 (already turned into b1's frame) and b1: unit bearings of the same tracks, in order. Fewer
// than three tracks: all are inliers.
TranslationRansacResult TranslationRansac(const std::vector<Eigen::Vector3d>& b0, const std::vector<Eigen::Vector3d>& b1,
                                          const TranslationRansacOptions& options);

// A track's distance (angle, rad) from the epipolar plane of translation t (unit): of b1 from the
// plane through t and b0; 0 where b0 is parallel to t (any b1 fits).
double EpipolarDistance(const Eigen::Vector3d& t, const Eigen::Vector3d& b0, const Eigen::Vector3d& b1);

}  // namespace omni::vio::internal
