// The detector's homography fit against a known homography and against cv::findHomography (the
// same estimator: normalised DLT, then Levenberg-Marquardt on the reprojection error).
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <random>

#include "../../calibration/src/homography.h"

namespace omni::calibration::internal {
namespace {

// A perspective view of a 0.5 m target plane, in pixels: metres -> pixels with a strong tilt.
Eigen::Matrix3d TrueHomography(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Matrix3d H;
  H << 900 + 100 * u(rng), 150 * u(rng), 640 + 50 * u(rng), 150 * u(rng), 900 + 100 * u(rng), 400 + 50 * u(rng), 0.6 * u(rng), 0.6 * u(rng), 1;
  return H;
}

double Cost(const Eigen::Matrix3d& H, const std::vector<Eigen::Vector2d>& from, const std::vector<Eigen::Vector2d>& to) {
  double c = 0;
  for (size_t i = 0; i < from.size(); ++i) c += (ApplyHomography(H, from[i]) - to[i]).squaredNorm();
  return c;
}

TEST(Homography, RecoversAnExactHomography) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> p(0, 0.5);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Matrix3d truth = TrueHomography(rng);
    std::vector<Eigen::Vector2d> from, to;
    for (int i = 0; i < 4 + trial; ++i) {
      from.emplace_back(p(rng), p(rng));
      to.push_back(ApplyHomography(truth, from.back()));
    }
    Eigen::Matrix3d H;
    ASSERT_TRUE(FitHomography(from, to, &H)) << trial;
    for (double x : {0.0, 0.25, 0.5})
      for (double y : {0.0, 0.25, 0.5}) EXPECT_LT((ApplyHomography(H, {x, y}) - ApplyHomography(truth, {x, y})).norm(), 1e-7) << trial;
  }
}

TEST(Homography, MatchesOpenCVOnNoisyPoints) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> p(0, 0.5);
  std::normal_distribution<double> noise(0, 0.5);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Matrix3d truth = TrueHomography(rng);
    std::vector<Eigen::Vector2d> from, to;
    std::vector<cv::Point2d> cv_from, cv_to;
    for (int i = 0; i < 8 + trial; ++i) {
      from.emplace_back(p(rng), p(rng));
      to.push_back(ApplyHomography(truth, from.back()) + Eigen::Vector2d(noise(rng), noise(rng)));
      cv_from.emplace_back(from.back().x(), from.back().y());
      cv_to.emplace_back(to.back().x(), to.back().y());
    }
    Eigen::Matrix3d H;
    ASSERT_TRUE(FitHomography(from, to, &H));
    const cv::Mat Hc = cv::findHomography(cv_from, cv_to, 0);
    ASSERT_FALSE(Hc.empty());
    Eigen::Matrix3d Hcv;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Hcv(r, c) = Hc.at<double>(r, c);
    // Both minimise the same reprojection error: ours at most OpenCV's (to rounding), and the
    // two predict the same points to well under the noise.
    const double ours = Cost(H, from, to), theirs = Cost(Hcv, from, to);
    EXPECT_LE(ours, theirs * (1 + 1e-6)) << trial;
    for (double x : {0.0, 0.25, 0.5})
      for (double y : {0.0, 0.25, 0.5}) EXPECT_LT((ApplyHomography(H, {x, y}) - ApplyHomography(Hcv, {x, y})).norm(), 1e-3) << trial;
  }
}

TEST(Homography, DegenerateSetsAreRefused) {
  Eigen::Matrix3d H;
  EXPECT_FALSE(FitHomography({{0, 0}, {1, 0}, {0, 1}}, {{0, 0}, {1, 0}, {0, 1}}, &H));          // Three points.
  EXPECT_FALSE(FitHomography({{0, 0}, {1, 0}, {0, 1}, {1, 1}}, {{0, 0}, {1, 0}, {0, 1}}, &H));  // Sizes differ.
  // All on one line.
  EXPECT_FALSE(FitHomography({{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}}, {{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}}, &H));
  // All in one place.
  EXPECT_FALSE(FitHomography({{1, 1}, {1, 1}, {1, 1}, {1, 1}}, {{0, 0}, {1, 0}, {0, 1}, {1, 1}}, &H));
}

}  // namespace
}  // namespace omni::calibration::internal
