// The gyro-aided RANSAC between keyframes: bearings of random points seen from two poses whose
// rotation is known, with pixel-sized noise and gross outliers displaced off their epipolar
// planes; the translation's direction and the outliers must come out, and a pure rotation must
// keep every track.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "../../batch_vio/src/translation_ransac.h"

namespace omni::vio::internal {
namespace {

constexpr double kFocal = 96.5;  // px/rad of the front end's cylinders.

struct Views {
  std::vector<Eigen::Vector3d> b0, b1;  // b0 already in the second view's frame (rotation removed).
  std::vector<bool> outlier;
};

// Points 1-8 m around the camera in every direction; the second view moved by t_true. noise_px:
// each bearing's perturbation; every outlier_every-th track pushed off its epipolar plane by
// 3-20 px.
Views Make(const Eigen::Vector3d& t_true, int n, double noise_px, int outlier_every, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  Views v;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    const Eigen::Vector3d p = dir * (1 + 7 * u(rng));
    Eigen::Vector3d b0 = p.normalized(), b1 = (p - t_true).normalized();
    const auto jitter = [&](Eigen::Vector3d b) { return (b + Eigen::Vector3d(g(rng), g(rng), g(rng)) * (noise_px / kFocal)).normalized(); };
    b0 = jitter(b0), b1 = jitter(b1);
    const bool out = outlier_every > 0 && i % outlier_every == 0;
    if (out) {
      // Off the plane through t and b0, along its normal.
      Eigen::Vector3d m = t_true.cross(b0);
      if (m.norm() < 1e-6) m = b0.unitOrthogonal();
      b1 = (b1 + m.normalized() * ((3 + 17 * u(rng)) / kFocal)).normalized();
    }
    v.b0.push_back(b0), v.b1.push_back(b1), v.outlier.push_back(out);
  }
  return v;
}

TEST(TranslationRansac, FindsTheDirectionAndTheOutliers) {
  const double threshold_px = 1.5;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const Eigen::Vector3d t(0.3 * std::cos(seed * 0.7), 0.2 * std::sin(seed * 1.3), 0.1);  // 0.3-0.4 m.
    const Views v = Make(t, 150, 0.2, 5, seed);                                            // 20% outliers.
    TranslationRansacOptions o;
    o.threshold_rad = threshold_px / kFocal;
    const TranslationRansacResult r = TranslationRansac(v.b0, v.b1, o);
    ASSERT_EQ(r.inliers.size(), v.b0.size());
    // The direction (either sign: the epipolar planes do not tell) within 1 deg.
    EXPECT_LT(std::acos(std::min(1.0, std::abs(r.t.dot(t.normalized())))), M_PI / 180) << "seed " << seed;
    int kept_outliers = 0, dropped_inliers = 0;
    for (size_t i = 0; i < v.b0.size(); ++i) {
      // An outlier is at least 3 px off its plane (the noise adds at most ~1 px): all dropped.
      kept_outliers += v.outlier[i] && r.inliers[i];
      // Inliers are within 0.2 px noise per bearing (a 5-sigma excursion of their distance is
      // about 1.4 px): all kept.
      dropped_inliers += !v.outlier[i] && !r.inliers[i];
    }
    EXPECT_EQ(kept_outliers, 0) << "seed " << seed;
    EXPECT_EQ(dropped_inliers, 0) << "seed " << seed;
    EXPECT_LE(r.iterations, o.max_iterations);
  }
}

TEST(TranslationRansac, PureRotationKeepsEveryTrack) {
  // No translation: no direction, and every track agrees (b1 = b0 up to the noise).
  const Views v = Make(Eigen::Vector3d::Zero(), 100, 0.2, 0, 3);
  TranslationRansacOptions o;
  o.threshold_rad = 1.5 / kFocal;
  const TranslationRansacResult r = TranslationRansac(v.b0, v.b1, o);
  EXPECT_TRUE(r.t.isZero());
  for (uint8_t in : r.inliers) EXPECT_TRUE(in);
}

TEST(TranslationRansac, DeterministicAndSmallInputs) {
  const Views v = Make(Eigen::Vector3d(0.2, 0, 0), 80, 0.3, 4, 9);
  TranslationRansacOptions o;
  o.threshold_rad = 1.5 / kFocal;
  const TranslationRansacResult a = TranslationRansac(v.b0, v.b1, o), b = TranslationRansac(v.b0, v.b1, o);
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.t, b.t);
  // Two tracks cannot outvote each other: both kept.
  const TranslationRansacResult two = TranslationRansac({v.b0[0], v.b0[1]}, {v.b1[0], v.b1[1]}, o);
  EXPECT_EQ(two.inliers, std::vector<uint8_t>({1, 1}));
  // The distance from a plane: a bearing in the plane is 0, one turned out of it by 1 mrad is 1 mrad.
  const Eigen::Vector3d t(1, 0, 0), b0(0, 0, 1);
  EXPECT_NEAR(EpipolarDistance(t, b0, Eigen::Vector3d(0.6, 0, 0.8)), 0.0, 1e-12);
  EXPECT_NEAR(EpipolarDistance(t, b0, Eigen::Vector3d(0, std::sin(1e-3), std::cos(1e-3))), 1e-3, 1e-9);
  EXPECT_EQ(EpipolarDistance(t, t, b0), 0.0);
}

}  // namespace
}  // namespace omni::vio::internal
