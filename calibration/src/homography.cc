#include "homography.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <cmath>

namespace omni::calibration::internal {
namespace {

// The similarity that moves the points' centroid to the origin and their mean distance from it
// to sqrt(2) (Hartley's normalisation). False where the points coincide.
bool Normalisation(const std::vector<Eigen::Vector2d>& p, Eigen::Matrix3d* T) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& x : p) c += x;
  c /= static_cast<double>(p.size());
  double d = 0;
  for (const Eigen::Vector2d& x : p) d += (x - c).norm();
  d /= static_cast<double>(p.size());
  if (!(d > 1e-12)) return false;
  const double s = std::sqrt(2.0) / d;
  *T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
  return true;
}

}  // namespace

bool FitHomography(const std::vector<Eigen::Vector2d>& from, const std::vector<Eigen::Vector2d>& to, Eigen::Matrix3d* H) {
  const size_t n = from.size();
  if (n < 4 || to.size() != n) return false;
  Eigen::Matrix3d Tf, Tt;
  if (!Normalisation(from, &Tf) || !Normalisation(to, &Tt)) return false;
  std::vector<Eigen::Vector2d> x(n), u(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = (Tf * from[i].homogeneous()).head<2>();
    u[i] = (Tt * to[i].homogeneous()).head<2>();
  }
  // DLT: h (row-major H) minimising |A h| with |h| = 1, two rows of A per point.
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (size_t i = 0; i < n; ++i) {
    Eigen::Matrix<double, 9, 1> r1, r2;
    r1 << x[i].x(), x[i].y(), 1, 0, 0, 0, -u[i].x() * x[i].x(), -u[i].x() * x[i].y(), -u[i].x();
    r2 << 0, 0, 0, x[i].x(), x[i].y(), 1, -u[i].y() * x[i].x(), -u[i].y() * x[i].y(), -u[i].y();
    AtA.noalias() += r1 * r1.transpose() + r2 * r2.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(AtA);
  if (eig.info() != Eigen::Success) return false;
  // The null vector must be unique: a second (near-)zero eigenvalue means a degenerate set.
  if (!(eig.eigenvalues()(1) > 1e-12 * std::max(1.0, eig.eigenvalues()(8)))) return false;
  Eigen::Matrix3d Hn = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(eig.eigenvectors().col(0).data());
  if (!(std::abs(Hn(2, 2)) > 1e-12)) return false;
  Hn /= Hn(2, 2);

  // Levenberg-Marquardt on the reprojection error (in the normalised `to` frame, a similarity of
  // the pixels': the same minimiser), H(2, 2) held at 1: 8 parameters. `cost` returns the squared
  // error of G and fills its normal equations.
  auto cost = [&](const Eigen::Matrix3d& G, Eigen::Matrix<double, 8, 8>* JtJ, Eigen::Matrix<double, 8, 1>* Jtr) {
    double c = 0;
    JtJ->setZero();
    Jtr->setZero();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = G * x[i].homogeneous();
      const double w = 1.0 / p.z();
      const Eigen::Vector2d e(p.x() * w - u[i].x(), p.y() * w - u[i].y());
      c += e.squaredNorm();
      const double px = p.x() * w, py = p.y() * w, a = x[i].x() * w, b = x[i].y() * w;
      Eigen::Matrix<double, 2, 8> J;
      J << a, b, w, 0, 0, 0, -px * a, -px * b, 0, 0, 0, a, b, w, -py * a, -py * b;
      JtJ->noalias() += J.transpose() * J;
      *Jtr += J.transpose() * e;
    }
    return c;
  };
  Eigen::Matrix<double, 8, 8> JtJ;
  Eigen::Matrix<double, 8, 1> Jtr;
  double c = cost(Hn, &JtJ, &Jtr), lambda = 1e-3;
  for (int it = 0; it < 10 && c > 0; ++it) {
    Eigen::Matrix<double, 8, 8> A = JtJ;
    A.diagonal() *= 1 + lambda;
    const Eigen::Matrix<double, 8, 1> step = A.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    Eigen::Matrix3d G = Hn;
    for (int k = 0; k < 8; ++k) G(k / 3, k % 3) += step(k);
    // The candidate's normal equations with its cost: kept if the step is taken (most are).
    Eigen::Matrix<double, 8, 8> JtJ_g;
    Eigen::Matrix<double, 8, 1> Jtr_g;
    const double cg = cost(G, &JtJ_g, &Jtr_g);
    if (cg < c) {
      const bool done = step.norm() < 1e-12 * (1 + Hn.norm()) || c - cg < 1e-15 * c;
      Hn = G;
      c = cg;
      JtJ = JtJ_g;
      Jtr = Jtr_g;
      lambda = std::max(lambda / 10, 1e-9);
      if (done) break;
    } else {
      lambda *= 10;
    }
  }
  Eigen::Matrix3d out = Tt.inverse() * Hn * Tf;
  if (!out.allFinite()) return false;
  if (std::abs(out(2, 2)) > 1e-12) out /= out(2, 2);
  *H = out;
  return true;
}

}  // namespace omni::calibration::internal
