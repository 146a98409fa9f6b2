// The window's Schur complements against the dense inverse: eliminating a block of x from
// H x = g must leave the same solution for the kept part of x.
#include <gtest/gtest.h>

#include <random>

#include "../../batch_vio/src/schur.h"

namespace omni::vio {
namespace {

// A random positive definite H = J^T J whose trailing `nl` variables (landmarks) each appear in
// their own rows of J with the dense ones, so that their block of H is diagonal.
Eigen::MatrixXd WindowInformation(int na, int nl, std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  const int rows_per_landmark = 3, dense_rows = 2 * na;
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(dense_rows + rows_per_landmark * nl, na + nl);
  for (int r = 0; r < dense_rows; ++r) {
    for (int c = 0; c < na; ++c) J(r, c) = n(*rng);
  }
  for (int l = 0; l < nl; ++l) {
    for (int k = 0; k < rows_per_landmark; ++k) {
      const int r = dense_rows + rows_per_landmark * l + k;
      for (int c = 0; c < na; ++c) J(r, c) = 0.3 * n(*rng);
      J(r, na + l) = n(*rng);
    }
  }
  return J.transpose() * J;
}

TEST(Schur, EliminatingTheLandmarksKeepsTheSolutionOfTheRest) {
  std::mt19937 rng(3);
  const int na = 12, nl = 30;
  const Eigen::MatrixXd H = WindowInformation(na, nl, &rng);
  // The landmark block is diagonal, as the helper assumes.
  const Eigen::MatrixXd D = H.bottomRightCorner(nl, nl);
  ASSERT_LT((D - Eigen::MatrixXd(D.diagonal().asDiagonal())).norm(), 1e-12);
  const Eigen::VectorXd g = Eigen::VectorXd::Random(na + nl);
  const Eigen::VectorXd ga = g.head(na), gl = g.tail(nl);
  const SchurReduced r = EliminateDiagonalBlock(H.topLeftCorner(na, na), H.topRightCorner(na, nl), D.diagonal(), 1e-12, &ga, &gl);
  const Eigen::VectorXd x_full = H.ldlt().solve(g);
  const Eigen::VectorXd x_kept = r.H.ldlt().solve(r.g);
  EXPECT_LT((x_kept - x_full.head(na)).norm(), 1e-9 * x_full.norm());
  // The reduced information is the inverse of the kept block of H^-1 (the marginal covariance).
  const Eigen::MatrixXd cov_kept = H.inverse().topLeftCorner(na, na);
  EXPECT_LT((r.H * cov_kept - Eigen::MatrixXd::Identity(na, na)).norm(), 1e-8);
}

TEST(Schur, AnUnconstrainedLandmarkContributesNothing) {
  std::mt19937 rng(5);
  const int na = 6, nl = 4;
  Eigen::MatrixXd H = WindowInformation(na, nl, &rng);
  // Landmark 2 is seen by no residual: its row, column and diagonal are zero.
  H.row(na + 2).setZero(), H.col(na + 2).setZero();
  const Eigen::VectorXd d = H.diagonal().tail(nl);
  const SchurReduced r = EliminateDiagonalBlock(H.topLeftCorner(na, na), H.topRightCorner(na, nl), d, 1e-12);
  ASSERT_TRUE(r.H.allFinite());
  // The same as eliminating the three constrained landmarks alone.
  std::vector<int> dense(na), seen = {na, na + 1, na + 3};
  for (int i = 0; i < na; ++i) dense[i] = i;
  const Eigen::MatrixXd Hs = H(seen, seen);
  const Eigen::MatrixXd expected = H(dense, dense) - H(dense, seen) * Hs.inverse() * H(seen, dense);
  EXPECT_LT((r.H - expected).norm(), 1e-9 * expected.norm());
  EXPECT_TRUE(r.g.size() == 0);  // No g given, none returned.
}

TEST(Schur, LeadingBlockThroughItsPseudoInverse) {
  std::mt19937 rng(7);
  const int n = 20, m = 8;
  const Eigen::MatrixXd H = WindowInformation(n, 0, &rng);
  const Eigen::VectorXd g = Eigen::VectorXd::Random(n);
  // Full rank: the ordinary Schur complement.
  const SchurReduced r = EliminateLeadingBlock(H, g, m, 1e-10);
  const Eigen::VectorXd x = H.ldlt().solve(g);
  EXPECT_LT((r.H.ldlt().solve(r.g) - x.tail(n - m)).norm(), 1e-8 * x.norm());
  // A direction of the eliminated block that no residual sees (a gauge, as the window's yaw and
  // position): the pseudo-inverse leaves it out instead of dividing by zero, and the reduced
  // system is what eliminating the observable part of the block alone gives.
  Eigen::MatrixXd Hg = H;
  Hg.row(0).setZero(), Hg.col(0).setZero();
  const SchurReduced rg = EliminateLeadingBlock(Hg, g, m, 1e-10);
  ASSERT_TRUE(rg.H.allFinite() && rg.g.allFinite());
  std::vector<int> obs, kept;
  for (int i = 1; i < m; ++i) obs.push_back(i);
  for (int i = m; i < n; ++i) kept.push_back(i);
  const Eigen::MatrixXd Hoo_inv = Hg(obs, obs).inverse();
  const Eigen::MatrixXd expected = Hg(kept, kept) - Hg(kept, obs) * Hoo_inv * Hg(obs, kept);
  EXPECT_LT((rg.H - expected).norm(), 1e-8 * expected.norm());
  const Eigen::VectorXd g_obs = g(obs);
  EXPECT_LT((rg.g - (g(kept) - Hg(kept, obs) * (Hoo_inv * g_obs))).norm(), 1e-8 * g.norm());
}

}  // namespace
}  // namespace omni::vio
