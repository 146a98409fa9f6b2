#pragma once
// The Schur complements of the sliding window's normal equations, shared by the marginalization
// prior and the covariance of the newest keyframe.
//
// In a window's information H = J^T J the landmarks' inverse depths form a diagonal block: every
// bearing residual touches one landmark. With the dense blocks (keyframes, extrinsics, the prior's
// blocks) first,
//
//   H = [ A   B  ]    g = [ g_a ]
//       [ B^T D  ]        [ g_l ],   D diagonal,
//
// eliminating the landmarks leaves S = A - B D^-1 B^T and s = g_a - B D^-1 g_l (a division per
// landmark, no factorization). A landmark whose D entry is below `min_information` is
// unconstrained and counts as 0 (contributes nothing) instead of dividing by ~0.
#include <Eigen/Dense>

namespace omni::vio {

struct SchurReduced {
  Eigen::MatrixXd H;  // A - B D^-1 B^T
  Eigen::VectorXd g;  // g_a - B D^-1 g_l (empty when no g was given)
};

inline Eigen::VectorXd InverseOrZero(const Eigen::VectorXd& d, double min_information) { return (d.array() > min_information).select(d.cwiseInverse(), 0.0); }

// Eliminates the diagonal block (diagonal `d`) of [A B; B^T diag(d)] (and of g = [g_a; g_l] when
// both are non-null).
inline SchurReduced EliminateDiagonalBlock(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::VectorXd& d, double min_information,
                                           const Eigen::VectorXd* g_a = nullptr, const Eigen::VectorXd* g_l = nullptr) {
  const Eigen::VectorXd d_inv = InverseOrZero(d, min_information);
  const Eigen::MatrixXd B_d = B * d_inv.asDiagonal();
  SchurReduced r;
  r.H = A;
  r.H.noalias() -= B_d * B.transpose();
  if (g_a && g_l) r.g = *g_a - B_d * *g_l;
  return r;
}

// The symmetric pseudo-inverse of a positive semi-definite matrix: eigenvalues at or below
// `min_eigenvalue` (directions the data does not constrain: the window's gauge) are left out.
inline Eigen::MatrixXd PseudoInverseSymmetric(const Eigen::MatrixXd& M, double min_eigenvalue) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (M + M.transpose()));
  const Eigen::VectorXd lam = es.eigenvalues();
  const Eigen::VectorXd lam_inv = (lam.array() > min_eigenvalue).select(lam.cwiseInverse(), 0.0);
  return es.eigenvectors() * lam_inv.asDiagonal() * es.eigenvectors().transpose();
}

// Eliminates the first m rows/columns of a dense system (H, g) through the pseudo-inverse of its
// m x m block: H_rr - H_rm H_mm^+ H_mr and g_r - H_rm H_mm^+ g_m.
inline SchurReduced EliminateLeadingBlock(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, int m, double min_eigenvalue) {
  const int k = static_cast<int>(H.rows()) - m;
  const Eigen::MatrixXd Hmm_inv = PseudoInverseSymmetric(H.topLeftCorner(m, m), min_eigenvalue);
  const Eigen::MatrixXd Hrm = H.bottomLeftCorner(k, m);
  SchurReduced r;
  r.H = H.bottomRightCorner(k, k) - Hrm * Hmm_inv * Hrm.transpose();
  r.g = g.tail(k) - Hrm * (Hmm_inv * g.head(m));
  return r;
}

}  // namespace omni::vio
