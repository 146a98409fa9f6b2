// The window's Levenberg-Marquardt with the landmarks' depths eliminated (window_solver.h)
// against Ceres on the same problems: a small window of keyframes (poses on their manifold, a
// Euclidean block with bounds), landmarks observed by the window's own bearing factors across
// keyframes and cameras, a prior fixing the gauge; with and without Huber-weighted outliers, with
// a landmark pushed to its depth bound. Both must reach the same minimum (cost and parameters),
// and the solver's information J^T J must equal the one Ceres evaluates there.
#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "../../batch_vio/src/factors.h"
#include "../../batch_vio/src/window_solver.h"

namespace omni::vio::internal {
namespace {

using PoseManifold = ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::EigenQuaternionManifold>;

const PoseManifold& PoseOnManifold() {
  static const PoseManifold m;
  return m;
}

// A quadratic pull of a scalar block towards a value (a 1-d Euclidean dense block's residual).
struct Pull {
  explicit Pull(double target, double weight) : target_(target), weight_(weight) {}
  template <typename T>
  bool operator()(const T* x, T* r) const {
    r[0] = T(weight_) * (x[0] - T(target_));
    return true;
  }
  double target_, weight_;
};

struct Window {
  static constexpr int kKeyframes = 5, kLandmarks = 60;
  std::vector<std::array<double, 7>> poses;
  std::vector<double> rho;
  double scalar = 0;  // A bounded dense block.
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  struct Term {
    ceres::CostFunction* cost;
    double huber;
    std::vector<double*> params;
  };
  std::vector<Term> terms;
  std::vector<std::pair<double*, std::pair<double, double>>> scalar_bounds;
  std::array<double, 7> pose0;  // The prior's value for the first pose.

  void Add(ceres::CostFunction* c, double huber, std::vector<double*> p) {
    costs.emplace_back(c);
    terms.push_back({c, huber, std::move(p)});
  }
};

std::array<double, 7> ToParams(const SE3& T) {
  const Eigen::Quaterniond q = T.so3();
  const Eigen::Vector3d t = T.translation();
  return {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()};
}

// Keyframes along a line with some rotation, two cameras looking sideways; landmarks around.
// The state starts perturbed from the truth; `outliers` corrupts a few observations.
std::unique_ptr<Window> MakeWindow(uint32_t seed, bool outliers, bool push_to_bound) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  auto w = std::make_unique<Window>();
  const SE3 T_imu_c0(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.05, 0, 0));
  const SE3 T_imu_c1(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.05, 0.05, 0));
  const std::vector<SE3> T_imu_cam = {T_imu_c0, T_imu_c1};
  std::vector<SE3> truth;
  for (int k = 0; k < Window::kKeyframes; ++k) {
    truth.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(0.3 * k, 0.05 * k, 0));
    SE3 start = truth.back();
    if (k > 0) {
      const Eigen::Vector3d dtheta = 0.01 * Eigen::Vector3d(n(rng), n(rng), n(rng));
      start = SE3(Eigen::Quaterniond(Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized())) * start.so3(),
                  start.translation() + 0.03 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
    }
    w->poses.push_back(ToParams(start));
  }
  w->pose0 = ToParams(truth[0]);
  w->rho.resize(Window::kLandmarks);
  const double scale = 300;  // px per unit bearing error.
  for (int l = 0; l < Window::kLandmarks; ++l) {
    const int cam = l % 2, anchor = l % 3;
    // A point in front of the anchor camera, 1.5-6 m away.
    const SE3 T_w_ca = truth[anchor] * T_imu_cam[cam];
    Eigen::Vector3d b_a(0.4 * n(rng), 0.3 * n(rng), 1.0);
    b_a.normalize();
    const double depth = 1.5 + 4.5 * std::uniform_real_distribution<double>(0, 1)(rng);
    const Eigen::Vector3d p_w = T_w_ca * (depth * b_a);
    w->rho[l] = 1.0 / depth * (1 + 0.2 * n(rng));
    const double lo = push_to_bound && l == 7 ? 1.2 / depth : 1.0 / 50, hi = 1.0 / 0.1;  // Landmark 7's true depth is out of bounds.
    w->scalar_bounds.push_back({&w->rho[l], {lo, hi}});
    w->rho[l] = std::clamp(w->rho[l], lo, hi);
    for (int k = 0; k < Window::kKeyframes; ++k) {
      for (int co = 0; co < 2; ++co) {
        if (k == anchor && co == cam) continue;
        const Eigen::Vector3d p_c = (truth[k] * T_imu_cam[co]).Inverse() * p_w;
        if (p_c.z() < 0.2) continue;
        Eigen::Vector3d b_o = p_c.normalized();
        b_o = (b_o + 0.5 / scale * Eigen::Vector3d(n(rng), n(rng), n(rng))).normalized();
        if (outliers && (l * 7 + k) % 23 == 0) b_o = (b_o + Eigen::Vector3d(0.05, -0.03, 0.02)).normalized();
        const double huber = outliers ? 2.0 : 0.0;
        if (k == anchor) {
          w->Add(new StereoBearingFactor(b_a, b_o, T_imu_cam[cam], T_imu_cam[co], scale), huber, {&w->rho[l]});
        } else {
          w->Add(new BearingFactor(b_a, b_o, T_imu_cam[cam], T_imu_cam[co], scale), huber, {w->poses[anchor].data(), w->poses[k].data(), &w->rho[l]});
        }
      }
    }
  }
  // The gauge: a prior on the first pose; a bounded scalar pulled past its bound.
  Eigen::MatrixXd J = 100 * Eigen::MatrixXd::Identity(6, 6);
  std::vector<PriorFactor::Block> b = {{w->poses[0].data(), std::vector<double>(w->pose0.begin(), w->pose0.end()), &PoseOnManifold(), 7, 6}};
  w->Add(new PriorFactor(std::move(b), J, Eigen::VectorXd::Zero(6)), 0, {w->poses[0].data()});
  w->Add(new ceres::AutoDiffCostFunction<Pull, 1, 1>(new Pull(0.7, 3.0)), 0, {&w->scalar});
  return w;
}

constexpr double kScalarLower = -0.5, kScalarUpper = 0.5;

void AddTo(WindowSolver* ws, Window* w) {
  for (auto& p : w->poses) ws->AddDenseBlock(p.data(), 7, &PoseOnManifold());
  ws->AddDenseBlock(&w->scalar, 1, nullptr, kScalarLower, kScalarUpper);
  for (const auto& [x, lu] : w->scalar_bounds) ws->AddScalarBlock(x, lu.first, lu.second);
  for (const auto& t : w->terms) ws->AddResidual(t.cost, t.huber, t.params);
}

WindowSolver::Summary SolveOurs(Window* w) {
  WindowSolver ws;
  AddTo(&ws, w);
  WindowSolver::Options o;
  o.max_iterations = 200;
  o.function_tolerance = 1e-15;
  return ws.Solve(o);
}

// The window as a Ceres problem (the cost functions stay the window's).
std::unique_ptr<ceres::Problem> CeresProblem(Window* w) {
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  auto problem = std::make_unique<ceres::Problem>(po);
  static PoseManifold manifold;
  for (auto& p : w->poses) problem->AddParameterBlock(p.data(), 7, &manifold);
  problem->AddParameterBlock(&w->scalar, 1);
  problem->SetParameterLowerBound(&w->scalar, 0, kScalarLower);
  problem->SetParameterUpperBound(&w->scalar, 0, kScalarUpper);
  for (const auto& [x, lu] : w->scalar_bounds) {
    problem->AddParameterBlock(x, 1);
    problem->SetParameterLowerBound(x, 0, lu.first);
    problem->SetParameterUpperBound(x, 0, lu.second);
  }
  for (const auto& t : w->terms) problem->AddResidualBlock(t.cost, t.huber > 0 ? new ceres::HuberLoss(t.huber) : nullptr, t.params);
  return problem;
}

// Ceres on the same problem; `hold`: a depth held constant at its lower bound (the reference for
// an active bound: Ceres' projection does not settle there on its own).
double SolveCeres(Window* w, int hold = -1) {
  std::unique_ptr<ceres::Problem> problem = CeresProblem(w);
  if (hold >= 0) {
    w->rho[hold] = w->scalar_bounds[hold].second.first;
    problem->SetParameterBlockConstant(&w->rho[hold]);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-14;
  so.gradient_tolerance = 1e-14;
  so.parameter_tolerance = 1e-12;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem.get(), &summary);
  return summary.final_cost;
}

// The same minimum: the cost within 1e-6 of Ceres' and not above it, the parameters within 1e-3
// (the window's scale rests on the 5 cm between its two cameras alone, a direction in which the
// cost is nearly flat: Ceres stops there up to 3e-4 away, at a cost 1e-7 higher).
void ExpectSameMinimum(uint32_t seed, bool outliers, int hold) {
  auto ours = MakeWindow(seed, outliers, hold >= 0), ref = MakeWindow(seed, outliers, hold >= 0);
  const WindowSolver::Summary s = SolveOurs(ours.get());
  const double ceres_cost = SolveCeres(ref.get(), hold);
  ASSERT_GT(s.accepted, 0);
  EXPECT_LT(s.final_cost, 0.1 * s.initial_cost);  // It did solve the problem (the outliers' cost remains).
  EXPECT_NEAR(s.final_cost, ceres_cost, 1e-6 * ceres_cost);
  EXPECT_LE(s.final_cost, ceres_cost * (1 + 1e-9));
  double pose_diff = 0, rho_diff = 0;
  for (int k = 0; k < Window::kKeyframes; ++k) {
    for (int i = 0; i < 7; ++i) pose_diff = std::max(pose_diff, std::abs(ours->poses[k][i] - ref->poses[k][i]));
  }
  for (int l = 0; l < Window::kLandmarks; ++l) rho_diff = std::max(rho_diff, std::abs(ours->rho[l] - ref->rho[l]) / ref->rho[l]);
  std::printf("cost %.9g (Ceres %.9g) in %d steps; largest pose difference %.2g, relative depth difference %.2g\n", s.final_cost, ceres_cost, s.iterations,
              pose_diff, rho_diff);
  EXPECT_LT(pose_diff, 1e-3);
  EXPECT_LT(rho_diff, 1e-3);
  EXPECT_DOUBLE_EQ(ours->scalar, kScalarUpper);  // Pulled towards 0.7: held at its bound.
  if (hold >= 0) {
    EXPECT_DOUBLE_EQ(ours->rho[hold], ours->scalar_bounds[hold].second.first);
  }
}

TEST(WindowSolver, ReachesCeresMinimum) { ExpectSameMinimum(1, false, -1); }
TEST(WindowSolver, ReachesCeresMinimumWithHuberOutliers) { ExpectSameMinimum(2, true, -1); }
// Landmark 7's true depth is nearer than its bound allows: it ends on the bound, with the rest
// where Ceres puts them with that depth held there.
TEST(WindowSolver, SettlesADepthOnItsBound) { ExpectSameMinimum(3, false, 7); }

TEST(WindowSolver, InformationIsCeresJacobianProduct) {
  auto w = MakeWindow(4, true, false);
  SolveOurs(w.get());
  WindowSolver ws;
  AddTo(&ws, w.get());
  const int nd = 6 * Window::kKeyframes;  // The poses (the scalar block left out).
  Eigen::MatrixXd A, W;
  Eigen::VectorXd d;
  ASSERT_TRUE(ws.Information(nd, &A, &W, &d));
  // Ceres' Jacobian with the loss applied, in the same block order.
  std::unique_ptr<ceres::Problem> problem = CeresProblem(w.get());
  ceres::Problem::EvaluateOptions eo;
  for (auto& p : w->poses) eo.parameter_blocks.push_back(p.data());
  for (double& r : w->rho) eo.parameter_blocks.push_back(&r);
  eo.apply_loss_function = true;
  ceres::CRSMatrix crs;
  ASSERT_TRUE(problem->Evaluate(eo, nullptr, nullptr, nullptr, &crs));
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
  }
  const Eigen::MatrixXd H = J.transpose() * J;
  const int nl = Window::kLandmarks;
  ASSERT_EQ(H.rows(), nd + nl);
  EXPECT_LT((A - H.topLeftCorner(nd, nd)).norm(), 1e-9 * H.norm());
  EXPECT_LT((W - H.topRightCorner(nd, nl)).norm(), 1e-9 * H.norm());
  EXPECT_LT((d - H.diagonal().tail(nl)).norm(), 1e-9 * H.norm());
}

}  // namespace
}  // namespace omni::vio::internal
