#pragma once
// The sliding window's nonlinear least squares (internal): Levenberg-Marquardt on the normal
// equations, the landmarks' inverse depths eliminated by their Schur complement.
//
// The window's structure is fixed: a few dense blocks (keyframe poses and speed/biases, the
// calibration when estimated; ~150-170 tangent dimensions) and many scalar blocks (inverse
// depths) that each residual touches at most once, so their block of J^T J is diagonal:
//
//   [ A    W ] [dx]     [g_x]
//   [ W^T  D ] [dl] = - [g_l],   D diagonal,
//
//   (A - W D^-1 W^T) dx = -g_x + W D^-1 g_l,   dl = -D^-1 (g_l + W^T dx).
//
// Ceres (DENSE_SCHUR) solves the same system, but a scalar eliminated block sends it to its
// dynamic-size Schur eliminator, and building and preprocessing a problem per solve cost as much
// again: 140 M instructions per window solve on the 6 s flight, against 25 M here. Residuals are
// Ceres cost functions (the same objects the marginalization and the outlier check evaluate);
// manifolds are Ceres manifolds; the Huber loss scales a residual and its Jacobian by
// sqrt(rho'(s)) as Ceres' Corrector does for a loss with rho'' <= 0.
//
// The trust region is Ceres' Levenberg-Marquardt's: J^T J + diag(J^T J) / radius, clamped
// diagonal, radius from 1e6 (Ceres: 1e4; window_solver.cc says why), a step kept when the cost falls by more than 1e-3 of the model's
// decrease, the radius grown by 1 / max(1/3, 1 - (2 rho - 1)^3) after a kept step and shrunk
// by a doubling factor after a rejected one. Bounds (inverse depths; a scalar dense block) are
// kept by projecting the step, as Ceres does without a line search. It stops after
// max_iterations steps (kept or not), when a kept step changed the cost by less than
// function_tolerance of it, or when the step is below 1e-8 of the parameters.
#include <cmath>
#include <limits>
#include <unordered_map>
#include <vector>

#include <ceres/ceres.h>

#include <Eigen/Core>

namespace omni::vio::internal {

// Ceres' HuberLoss(huber) on a residual of squared norm s (huber 0: none): its share of the cost,
// rho(s) / 2, and sqrt(rho'(s)), the weight Ceres' Corrector puts on the residual and its Jacobian
// (rho'' <= 0: no second-order term). The window's solve and its marginalization both use it.
struct Robust {
  double cost, scale;
};
inline Robust HuberOf(double s, double huber) {
  if (huber > 0 && s > huber * huber) {
    const double sqrt_s = std::sqrt(s);
    return {0.5 * (2 * huber * sqrt_s - huber * huber), std::sqrt(huber / sqrt_s)};
  }
  return {0.5 * s, 1.0};
}

class WindowSolver {
 public:
  struct Options {
    int max_iterations = 10;
    double function_tolerance = 1e-4;
    double max_time_s = 0;  // 0: none.
  };
  struct Summary {
    int iterations = 0;  // Steps tried.
    int accepted = 0;
    double initial_cost = 0, final_cost = 0;  // 1/2 sum of rho(|r|^2).
    bool converged = false;                   // A tolerance was met (not the iteration or time cap).
  };

  // A block solved densely; `manifold` null: Euclidean. Bounds only for a block of size 1.
  void AddDenseBlock(double* x, int ambient, const ceres::Manifold* manifold = nullptr, double lower = -std::numeric_limits<double>::infinity(),
                     double upper = std::numeric_limits<double>::infinity());
  // A scalar block eliminated by the Schur complement; every residual touches it at most once.
  void AddScalarBlock(double* x, double lower, double upper);
  // A residual over registered blocks (at most one of them scalar; a block not registered joins
  // as a dense Euclidean one, as Ceres adds it), with a Huber loss of threshold `huber` (0: none).
  // The cost function must outlive Solve().
  void AddResidual(const ceres::CostFunction* cost, double huber, const std::vector<double*>& params);

  Summary Solve(const Options& options);

  // J^T J at the current parameters (robust weights applied) over the first `dense_dims` dense
  // tangent dimensions and every scalar block: A (dense_dims^2), W (dense_dims x scalars) and the
  // diagonal d of the scalar blocks. False when a cost function fails.
  bool Information(int dense_dims, Eigen::MatrixXd* A, Eigen::MatrixXd* W, Eigen::VectorXd* d);

  // The problem's size, for summaries.
  int num_scalar_blocks() const { return static_cast<int>(scalars_.size()); }

 private:
  struct Dense {
    double* x;
    int ambient, tangent, offset;  // offset: into the dense tangent vector.
    const ceres::Manifold* manifold;
    double lower, upper;
  };
  struct Scalar {
    double* x;
    double lower, upper;
  };
  struct Residual {
    const ceres::CostFunction* cost;
    double huber;
    int first, count;  // Its parameters in params_, dense_of_ and w_at_ (one flat store: no allocations per residual).
    int scalar = -1;   // Index into scalars_ (or -1).
  };
  // The linearized system at the current point, landmark parts kept per scalar block.
  struct Linear {
    std::vector<double> A, g;            // n x n (row-major), n.
    std::vector<double> h, gl;           // Per scalar block: J^T J and J^T r.
    std::vector<std::vector<double>> w;  // Per scalar block: its W column's segments (w_ranges_), in order.
  };

  // Evaluates the cost (and, with `lin`, the linear system) at the current parameters; false
  // when a cost function fails or gives a non-finite value.
  bool Evaluate(double* cost, Linear* lin);
  // Evaluate's steps: the manifold blocks' Plus Jacobians and the zeroed system; one residual's
  // tangent Jacobians (robust-scaled); its part of J^T J, J^T r and the scalar's column.
  struct Scratch {
    std::vector<std::vector<double>> plus;  // Per dense block: its Plus Jacobian (ambient x tangent, row-major).
    std::vector<double> r, J_amb, J_tan;
    std::vector<double*> J_ptr;
    std::vector<size_t> tan_at;  // Per parameter: start of its tangent Jacobian in J_tan.
  };
  bool StartLinear(Linear* lin, Scratch* sc);
  void TangentJacobians(const Residual& res, int m, double scale, Scratch* sc) const;
  void Accumulate(const Residual& res, int m, const Scratch& sc, Linear* lin) const;
  // Solves the damped system; false when the reduced matrix is not positive definite.
  bool SolveDamped(const Linear& lin, double inv_radius, std::vector<double>* dx, std::vector<double>* dl) const;
  // Scalar block l's column of W times a dense vector.
  double WDot(const Linear& lin, size_t l, const double* x) const;
  // The model's decrease -(g^T d + d^T H d / 2) of a step (undamped H).
  double ModelDecrease(const Linear& lin, const std::vector<double>& dx, const std::vector<double>& dl) const;

  std::vector<Dense> dense_;
  std::vector<Scalar> scalars_;
  std::vector<Residual> residuals_;
  std::vector<double*> params_;  // Per residual parameter: the block,
  std::vector<int> dense_of_;    // its index into dense_ (-1: the scalar block),
  std::vector<int> w_at_;        // and where its segment starts in the scalar's W column (dense ones).
  int n_ = 0;                    // Dense tangent dimensions.
  std::unordered_map<const double*, int> dense_index_, scalar_index_;
  // W's sparsity, the same at every linearization: per scalar block, the (dense offset, length)
  // of the segments its column has (the dense blocks its residuals share with it).
  std::vector<std::vector<std::pair<int, int>>> w_ranges_;
  bool layout_ready_ = false;
  void PrepareLayout();
};

}  // namespace omni::vio::internal
