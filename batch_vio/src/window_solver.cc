#include "window_solver.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <Eigen/Cholesky>

namespace omni::vio::internal {

namespace {

constexpr double kMinDiagonal = 1e-6, kMaxDiagonal = 1e32;  // Ceres' min/max_lm_diagonal.
// Ceres starts at 1e4; the window starts near its optimum (the last solve's, one keyframe on),
// where a nearly Gauss-Newton first step pays: 3.5 steps per solve from 1e4 on the 6 s flight,
// 2.7 from 1e6, 2.5 from 1e8 (whose rejected steps take longer to shrink, the window re-started
// after a failure). Six 30 s flights, before depths on a bound were held: mean ATE 1.20, 1.11,
// 1.08 cm, RPE 1 m 0.99, 0.94, 1.00 cm; with them, from 1e6: 1.03 and 0.97 cm.
constexpr double kInitialRadius = 1e6;
constexpr double kMaxRadius = 1e16, kMinRadius = 1e-32;
constexpr double kMinRelativeDecrease = 1e-3;
constexpr double kParameterTolerance = 1e-8;

double Clamped(double d) { return std::clamp(d, kMinDiagonal, kMaxDiagonal); }

// A bounded variable at a bound that its gradient g (of the cost) pushes it past: the active
// constraints of a projected Newton step, which keeps it there while the others move.
bool AtBound(double x, double g, double lower, double upper) { return (x <= lower && g > 0) || (x >= upper && g < 0); }

}  // namespace

void WindowSolver::AddDenseBlock(double* x, int ambient, const ceres::Manifold* manifold, double lower, double upper) {
  if (dense_index_.count(x)) return;
  const int tangent = manifold ? manifold->TangentSize() : ambient;
  dense_index_[x] = static_cast<int>(dense_.size());
  dense_.push_back({x, ambient, tangent, n_, manifold, lower, upper});
  n_ += tangent;
}

void WindowSolver::AddScalarBlock(double* x, double lower, double upper) {
  if (scalar_index_.count(x)) return;
  scalar_index_[x] = static_cast<int>(scalars_.size());
  scalars_.push_back({x, lower, upper});
}

void WindowSolver::AddResidual(const ceres::CostFunction* cost, double huber, const std::vector<double*>& params) {
  Residual r{cost, huber, static_cast<int>(params_.size()), static_cast<int>(params.size()), -1};
  const std::vector<int32_t>& sizes = cost->parameter_block_sizes();
  for (size_t k = 0; k < params.size(); ++k) {
    params_.push_back(params[k]);
    auto s = scalar_index_.find(params[k]);
    if (s != scalar_index_.end()) {
      r.scalar = s->second;
      dense_of_.push_back(-1);
      continue;
    }
    AddDenseBlock(params[k], sizes[k]);  // Registers an unknown block (Euclidean); a known one stays.
    dense_of_.push_back(dense_index_.at(params[k]));
  }
  residuals_.push_back(r);
  layout_ready_ = false;
}

void WindowSolver::PrepareLayout() {
  w_ranges_.assign(scalars_.size(), {});
  w_at_.assign(params_.size(), -1);
  for (const Residual& res : residuals_) {
    if (res.scalar < 0) continue;
    auto& ranges = w_ranges_[res.scalar];
    for (int k = res.first; k < res.first + res.count; ++k) {
      if (dense_of_[k] < 0) continue;
      const Dense& d = dense_[dense_of_[k]];
      int at = 0;
      bool found = false;
      for (const auto& [off, len] : ranges) {
        if (off == d.offset) {
          found = true;
          break;
        }
        at += len;
      }
      if (!found) ranges.push_back({d.offset, d.tangent});
      w_at_[k] = at;
    }
  }
  layout_ready_ = true;
}

bool WindowSolver::StartLinear(Linear* lin, Scratch* sc) {
  sc->plus.resize(dense_.size());
  for (size_t k = 0; k < dense_.size(); ++k) {
    const Dense& d = dense_[k];
    if (!d.manifold) continue;
    sc->plus[k].resize(static_cast<size_t>(d.ambient) * d.tangent);
    if (!d.manifold->PlusJacobian(d.x, sc->plus[k].data())) return false;
  }
  lin->A.assign(static_cast<size_t>(n_) * n_, 0.0);
  lin->g.assign(n_, 0.0);
  lin->h.assign(scalars_.size(), 0.0);
  lin->gl.assign(scalars_.size(), 0.0);
  if (!layout_ready_) PrepareLayout();
  lin->w.resize(scalars_.size());
  for (size_t l = 0; l < scalars_.size(); ++l) {
    int size = 0;
    for (const auto& range : w_ranges_[l]) size += range.second;
    lin->w[l].assign(size, 0.0);
  }
  return true;
}

bool WindowSolver::Evaluate(double* cost, Linear* lin) {
  *cost = 0;
  Scratch sc;
  if (lin && !StartLinear(lin, &sc)) return false;
  for (const Residual& res : residuals_) {
    const int m = res.cost->num_residuals();
    const std::vector<int32_t>& sizes = res.cost->parameter_block_sizes();
    const size_t np = res.count;
    double* const* params = params_.data() + res.first;
    sc.r.resize(m);
    if (lin) {
      size_t total = 0;
      for (size_t k = 0; k < np; ++k) total += static_cast<size_t>(m) * sizes[k];
      sc.J_amb.resize(total);
      sc.J_ptr.resize(np);
      total = 0;
      for (size_t k = 0; k < np; ++k) sc.J_ptr[k] = sc.J_amb.data() + total, total += static_cast<size_t>(m) * sizes[k];
    }
    if (!res.cost->Evaluate(params, sc.r.data(), lin ? sc.J_ptr.data() : nullptr)) return false;
    double s = 0;
    for (int i = 0; i < m; ++i) s += sc.r[i] * sc.r[i];
    if (!std::isfinite(s)) return false;
    const Robust robust = HuberOf(s, res.huber);
    *cost += robust.cost;
    if (!lin) continue;
    for (int i = 0; i < m; ++i) sc.r[i] *= robust.scale;
    TangentJacobians(res, m, robust.scale, &sc);
    Accumulate(res, m, sc, lin);
  }
  if (lin) {
    // Mirror the upper triangle (the diagonal blocks were added whole, those above it once).
    for (int i = 0; i < n_; ++i) {
      for (int j = i + 1; j < n_; ++j) lin->A[static_cast<size_t>(j) * n_ + i] = lin->A[static_cast<size_t>(i) * n_ + j];
    }
  }
  return std::isfinite(*cost);
}

// Tangent Jacobians (m x tangent, row-major), robust-scaled.
void WindowSolver::TangentJacobians(const Residual& res, int m, double scale, Scratch* sc) const {
  const std::vector<int32_t>& sizes = res.cost->parameter_block_sizes();
  const size_t np = res.count;
  const int* dense = dense_of_.data() + res.first;
  sc->tan_at.resize(np);
  size_t total = 0;
  for (size_t k = 0; k < np; ++k) sc->tan_at[k] = total, total += static_cast<size_t>(m) * (dense[k] >= 0 ? dense_[dense[k]].tangent : 1);
  sc->J_tan.assign(total, 0.0);
  for (size_t k = 0; k < np; ++k) {
    const double* Ja = sc->J_ptr[k];
    double* Jt = sc->J_tan.data() + sc->tan_at[k];
    const int amb = sizes[k];
    if (dense[k] >= 0 && dense_[dense[k]].manifold && m == 2 && amb == 7 && dense_[dense[k]].tangent == 6) {
      // A bearing residual's pose block (the common case, fixed sizes).
      using M27 = Eigen::Matrix<double, 2, 7, Eigen::RowMajor>;
      using M76 = Eigen::Matrix<double, 7, 6, Eigen::RowMajor>;
      using M26 = Eigen::Matrix<double, 2, 6, Eigen::RowMajor>;
      Eigen::Map<M26>(Jt).noalias() = scale * (Eigen::Map<const M27>(Ja) * Eigen::Map<const M76>(sc->plus[dense[k]].data()));
    } else if (dense[k] >= 0 && dense_[dense[k]].manifold) {
      const int tan = dense_[dense[k]].tangent;
      const double* P = sc->plus[dense[k]].data();
      for (int i = 0; i < m; ++i) {
        for (int a = 0; a < amb; ++a) {
          const double v = Ja[i * amb + a];
          if (v == 0) continue;
          for (int t = 0; t < tan; ++t) Jt[i * tan + t] += v * P[a * tan + t];
        }
      }
      for (int i = 0; i < m * tan; ++i) Jt[i] *= scale;
    } else {
      for (int i = 0; i < m * amb; ++i) Jt[i] = Ja[i] * scale;
    }
  }
}

// J^T J (blocks on or above the diagonal), J^T r, and with a scalar block its column of J^T J
// and its own entries.
void WindowSolver::Accumulate(const Residual& res, int m, const Scratch& sc, Linear* lin) const {
  const size_t np = res.count;
  const int* dense = dense_of_.data() + res.first;
  const int* w_at = w_at_.data() + res.first;
  const std::vector<double>& r = sc.r;
  const double* c = nullptr;  // The scalar block's Jacobian column (m).
  for (size_t k = 0; k < np; ++k) {
    if (dense[k] < 0) c = sc.J_tan.data() + sc.tan_at[k];
  }
  for (size_t a = 0; a < np; ++a) {
    if (dense[a] < 0) continue;
    const Dense& da = dense_[dense[a]];
    const double* Ja = sc.J_tan.data() + sc.tan_at[a];
    const bool fixed = m == 2 && da.tangent == 6;  // A bearing residual's pose block.
    using M26 = Eigen::Matrix<double, 2, 6, Eigen::RowMajor>;
    using V6 = Eigen::Matrix<double, 6, 1>;
    if (fixed) {
      Eigen::Map<V6>(lin->g.data() + da.offset).noalias() += Eigen::Map<const M26>(Ja).transpose() * Eigen::Map<const Eigen::Vector2d>(r.data());
    } else {
      for (int i = 0; i < da.tangent; ++i) {
        double gi = 0;
        for (int row = 0; row < m; ++row) gi += Ja[row * da.tangent + i] * r[row];
        lin->g[da.offset + i] += gi;
      }
    }
    for (size_t b = 0; b < np; ++b) {
      if (dense[b] < 0) continue;
      const Dense& db = dense_[dense[b]];
      // Blocks on or above the diagonal only (the lower triangle is mirrored at the end).
      if (db.offset < da.offset) continue;
      const double* Jb = sc.J_tan.data() + sc.tan_at[b];
      if (fixed && db.tangent == 6) {
        Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>, 0, Eigen::OuterStride<>> Ab(lin->A.data() + static_cast<size_t>(da.offset) * n_ + db.offset,
                                                                                             Eigen::OuterStride<>(n_));
        Ab.noalias() += Eigen::Map<const M26>(Ja).transpose() * Eigen::Map<const M26>(Jb);
        continue;
      }
      for (int i = 0; i < da.tangent; ++i) {
        double* Arow = lin->A.data() + static_cast<size_t>(da.offset + i) * n_ + db.offset;
        for (int row = 0; row < m; ++row) {
          const double v = Ja[row * da.tangent + i];
          if (v == 0) continue;
          const double* Jb_row = Jb + row * db.tangent;
          for (int j = 0; j < db.tangent; ++j) Arow[j] += v * Jb_row[j];
        }
      }
    }
    if (c) {  // This block's part of the scalar's column of J^T J.
      double* w = lin->w[res.scalar].data() + w_at[a];
      if (fixed) {
        Eigen::Map<V6>(w).noalias() += Eigen::Map<const M26>(Ja).transpose() * Eigen::Map<const Eigen::Vector2d>(c);
        continue;
      }
      for (int i = 0; i < da.tangent; ++i) {
        double v = 0;
        for (int row = 0; row < m; ++row) v += Ja[row * da.tangent + i] * c[row];
        w[i] += v;
      }
    }
  }
  if (c) {
    double hh = 0, gg = 0;
    for (int row = 0; row < m; ++row) hh += c[row] * c[row], gg += c[row] * r[row];
    lin->h[res.scalar] += hh;
    lin->gl[res.scalar] += gg;
  }
}

bool WindowSolver::SolveDamped(const Linear& lin, double inv_radius, std::vector<double>* dx, std::vector<double>* dl) const {
  Eigen::MatrixXd S = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(lin.A.data(), n_, n_);
  Eigen::VectorXd rhs = -Eigen::Map<const Eigen::VectorXd>(lin.g.data(), n_);
  for (int i = 0; i < n_; ++i) S(i, i) += Clamped(lin.A[static_cast<size_t>(i) * n_ + i]) * inv_radius;
  std::vector<double> inv(scalars_.size());
  for (size_t l = 0; l < scalars_.size(); ++l) {
    if (AtBound(*scalars_[l].x, lin.gl[l], scalars_[l].lower, scalars_[l].upper)) {
      inv[l] = 0;  // Held at its bound for this step: no part in the others' step.
      continue;
    }
    inv[l] = 1.0 / (lin.h[l] + Clamped(lin.h[l]) * inv_radius);
    const auto& ranges = w_ranges_[l];
    const std::vector<double>& w = lin.w[l];
    size_t at_p = 0;
    for (const auto& [op, lp] : ranges) {
      for (int i = 0; i < lp; ++i) rhs[op + i] += w[at_p + i] * lin.gl[l] * inv[l];
      size_t at_q = 0;
      for (const auto& [oq, lq] : ranges) {
        if (lp == 6 && lq == 6) {  // Two poses' segments (the common case, fixed sizes).
          using V6 = Eigen::Matrix<double, 6, 1>;
          S.block<6, 6>(op, oq).noalias() -= (inv[l] * Eigen::Map<const V6>(w.data() + at_p)) * Eigen::Map<const V6>(w.data() + at_q).transpose();
          at_q += lq;
          continue;
        }
        for (int i = 0; i < lp; ++i) {
          const double wi = w[at_p + i] * inv[l];
          for (int j = 0; j < lq; ++j) S(op + i, oq + j) -= wi * w[at_q + j];
        }
        at_q += lq;
      }
      at_p += lp;
    }
  }
  // A bounded dense block held at its bound likewise.
  for (const Dense& d : dense_) {
    if (d.ambient != 1 || d.manifold || !AtBound(*d.x, lin.g[d.offset], d.lower, d.upper)) continue;
    S.row(d.offset).setZero(), S.col(d.offset).setZero();
    S(d.offset, d.offset) = 1, rhs[d.offset] = 0;
  }
  const Eigen::LLT<Eigen::MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::VectorXd x = llt.solve(rhs);
  if (!x.allFinite()) return false;
  dx->assign(x.data(), x.data() + n_);
  dl->resize(scalars_.size());
  for (size_t l = 0; l < scalars_.size(); ++l) (*dl)[l] = -(lin.gl[l] + WDot(lin, l, x.data())) * inv[l];  // 0 for one held at its bound.
  return true;
}

double WindowSolver::WDot(const Linear& lin, size_t l, const double* x) const {
  double wx = 0;
  size_t at = 0;
  for (const auto& [off, len] : w_ranges_[l]) {
    for (int i = 0; i < len; ++i) wx += lin.w[l][at + i] * x[off + i];
    at += len;
  }
  return wx;
}

double WindowSolver::ModelDecrease(const Linear& lin, const std::vector<double>& dx, const std::vector<double>& dl) const {
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> A(lin.A.data(), n_, n_);
  const Eigen::Map<const Eigen::VectorXd> x(dx.data(), n_), g(lin.g.data(), n_);
  double gd = g.dot(x), dHd = x.dot(A * x);
  for (size_t l = 0; l < scalars_.size(); ++l) {
    const double wx = WDot(lin, l, dx.data());
    gd += lin.gl[l] * dl[l];
    dHd += 2 * dl[l] * wx + lin.h[l] * dl[l] * dl[l];
  }
  return -(gd + 0.5 * dHd);
}

WindowSolver::Summary WindowSolver::Solve(const Options& o) {
  Summary s;
  const auto t0 = std::chrono::steady_clock::now();
  Linear lin;
  double cost = 0;
  if (!Evaluate(&cost, &lin)) return s;
  s.initial_cost = s.final_cost = cost;
  double radius = kInitialRadius, decrease_factor = 2;
  // The current point, to go back to after a rejected step.
  std::vector<std::vector<double>> saved_dense(dense_.size());
  std::vector<double> saved_scalar(scalars_.size());
  std::vector<double> dx, dl, plus_out;
  for (int it = 0; it < o.max_iterations; ++it) {
    if (o.max_time_s > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > o.max_time_s) break;
    ++s.iterations;
    if (!SolveDamped(lin, 1.0 / radius, &dx, &dl)) {
      radius /= decrease_factor, decrease_factor *= 2;
      if (radius < kMinRadius) break;
      continue;
    }
    // The step, projected onto the bounds; its norm against the parameters'.
    double step2 = 0, x2 = 0;
    for (size_t k = 0; k < dense_.size(); ++k) {
      const Dense& d = dense_[k];
      saved_dense[k].assign(d.x, d.x + d.ambient);
      for (int i = 0; i < d.ambient; ++i) x2 += d.x[i] * d.x[i];
      if (d.manifold) {
        plus_out.resize(d.ambient);
        d.manifold->Plus(d.x, dx.data() + d.offset, plus_out.data());
        std::copy(plus_out.begin(), plus_out.end(), d.x);
        for (int i = 0; i < d.tangent; ++i) step2 += dx[d.offset + i] * dx[d.offset + i];
      } else {
        for (int i = 0; i < d.ambient; ++i) {
          const double v = std::clamp(d.x[i] + dx[d.offset + i], d.lower, d.upper);
          dx[d.offset + i] = v - d.x[i];
          step2 += dx[d.offset + i] * dx[d.offset + i];
          d.x[i] = v;
        }
      }
    }
    for (size_t l = 0; l < scalars_.size(); ++l) {
      const Scalar& sc = scalars_[l];
      saved_scalar[l] = *sc.x;
      x2 += *sc.x * *sc.x;
      const double v = std::clamp(*sc.x + dl[l], sc.lower, sc.upper);
      dl[l] = v - *sc.x;
      step2 += dl[l] * dl[l];
      *sc.x = v;
    }
    const auto restore = [&] {
      for (size_t k = 0; k < dense_.size(); ++k) std::copy(saved_dense[k].begin(), saved_dense[k].end(), dense_[k].x);
      for (size_t l = 0; l < scalars_.size(); ++l) *scalars_[l].x = saved_scalar[l];
    };
    if (std::sqrt(step2) <= kParameterTolerance * (std::sqrt(x2) + kParameterTolerance)) {
      restore();
      s.converged = true;
      break;
    }
    const double model = ModelDecrease(lin, dx, dl);
    double new_cost = 0;
    const bool ok = Evaluate(&new_cost, nullptr);
    const double rho = ok && model > 0 ? (cost - new_cost) / model : -1;
    if (!(rho > kMinRelativeDecrease)) {
      restore();
      radius /= decrease_factor, decrease_factor *= 2;
      if (radius < kMinRadius) break;
      continue;
    }
    ++s.accepted;
    const double change = cost - new_cost;
    radius = std::min(kMaxRadius, radius / std::max(1.0 / 3.0, 1.0 - std::pow(2 * rho - 1, 3)));
    decrease_factor = 2;
    const bool small = std::abs(change) <= o.function_tolerance * cost;
    cost = new_cost;
    if (small) {
      s.converged = true;
      break;
    }
    if (it + 1 < o.max_iterations && !Evaluate(&cost, &lin)) break;
  }
  s.final_cost = cost;
  return s;
}

bool WindowSolver::Information(int dense_dims, Eigen::MatrixXd* A, Eigen::MatrixXd* W, Eigen::VectorXd* d) {
  Linear lin;
  double cost = 0;
  if (dense_dims > n_ || !Evaluate(&cost, &lin)) return false;
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> full(lin.A.data(), n_, n_);
  *A = full.topLeftCorner(dense_dims, dense_dims);
  *W = Eigen::MatrixXd::Zero(dense_dims, static_cast<Eigen::Index>(scalars_.size()));
  *d = Eigen::Map<const Eigen::VectorXd>(lin.h.data(), static_cast<Eigen::Index>(lin.h.size()));
  for (size_t l = 0; l < scalars_.size(); ++l) {
    size_t at = 0;
    for (const auto& [off, len] : w_ranges_[l]) {
      for (int i = 0; i < len; ++i) {
        if (off + i < dense_dims) (*W)(off + i, static_cast<Eigen::Index>(l)) = lin.w[l][at + i];
      }
      at += len;
    }
  }
  return true;
}

}  // namespace omni::vio::internal
