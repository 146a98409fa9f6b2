#pragma once
// The plane-to-plane homography of point correspondences (internal to the calibration): what
// cv::findHomography(from, to, 0) computes (a normalised DLT over all points, then
// Levenberg-Marquardt on the reprojection error in `to`), in fixed-size Eigen arithmetic. The
// detector fits one per missing or checked tag, from a few dozen points: OpenCV's generic solver
// there was a seventh of the detection's time.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace omni::calibration::internal {

// H with to ~ H * from (homogeneous), H(2, 2) = 1 where it is not ~0. False with fewer than four
// points or a degenerate configuration (all on a line, coincident).
bool FitHomography(const std::vector<Eigen::Vector2d>& from, const std::vector<Eigen::Vector2d>& to, Eigen::Matrix3d* H);

// H applied to a point (its homogeneous division).
inline Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) { return (H * p.homogeneous()).hnormalized(); }

}  // namespace omni::calibration::internal
