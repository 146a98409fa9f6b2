// IMU preintegration against the simulator's exact kinematics, its bias Jacobians against
// re-integration, and its covariance against Monte Carlo.
#include <gtest/gtest.h>

#include <random>

#include "omni/sim/trajectory.h"
#include "omni/vio/imu_preintegration.h"

namespace omni::vio {
namespace {

const Eigen::Vector3d kG(0, 0, -9.81);

ImuNoise Noise() {
  ImuNoise n;
  n.accelerometer_noise_density = 0.002;
  n.gyroscope_noise_density = 0.0002;
  n.accelerometer_random_walk = 1e-4;
  n.gyroscope_random_walk = 1e-5;
  return n;
}

Preintegration IntegrateTrajectory(const sim::Trajectory& traj, double t0, double t1, const Eigen::Vector3d& bg,
                                   const Eigen::Vector3d& ba, const Eigen::Vector3d& true_bg = Eigen::Vector3d::Zero(),
                                   const Eigen::Vector3d& true_ba = Eigen::Vector3d::Zero()) {
  auto meas = [&](double t, Eigen::Vector3d* g, Eigen::Vector3d* a) {
    const sim::KinematicState k = traj.State(t);
    *g = k.omega_body + true_bg;
    *a = k.q_world_body.conjugate() * (k.a_world - kG) + true_ba;
  };
  Eigen::Vector3d g, a;
  meas(t0, &g, &a);
  Preintegration p(Noise(), g, a, bg, ba);
  const int n = static_cast<int>(std::lround((t1 - t0) * 500));
  for (int i = 1; i <= n; ++i) {
    meas(t0 + i * 0.002, &g, &a);
    p.Integrate(0.002, g, a);
  }
  return p;
}

TEST(Preintegration, PredictsTheTrajectory) {
  sim::TrajectoryOptions o;
  o.scenario = sim::Scenario::kRandom;
  auto traj = sim::Trajectory::Create(o);
  ASSERT_TRUE(traj.ok());
  double worst_p = 0, worst_q = 0;
  for (double t0 = 5; t0 < 60; t0 += 7.3) {
    const double t1 = t0 + 0.5;
    const Preintegration p = IntegrateTrajectory(*traj, t0, t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    const sim::KinematicState a = traj->State(t0), b = traj->State(t1);
    Eigen::Vector3d pj, vj;
    Eigen::Quaterniond qj;
    p.Predict(a.p_world, a.q_world_body, a.v_world, kG, &pj, &qj, &vj);
    worst_p = std::max(worst_p, (pj - b.p_world).norm());
    worst_q = std::max(worst_q, LogSO3(qj.conjugate() * b.q_world_body).norm());
  }
  std::printf("0.5 s preintegration at 500 Hz: worst position error %.2e m, rotation %.2e rad\n", worst_p, worst_q);
  EXPECT_LT(worst_p, 1e-4);  // Midpoint integration of a smooth trajectory: O(dt^2).
  EXPECT_LT(worst_q, 1e-5);
}

TEST(Preintegration, BiasJacobiansMatchReintegration) {
  sim::TrajectoryOptions o;
  o.scenario = sim::Scenario::kRandom;
  auto traj = sim::Trajectory::Create(o);
  ASSERT_TRUE(traj.ok());
  const Preintegration p0 = IntegrateTrajectory(*traj, 20, 20.4, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  const Eigen::Vector3d dbg(0.004, -0.003, 0.005), dba(0.03, 0.05, -0.04);
  const Preintegration p1 = IntegrateTrajectory(*traj, 20, 20.4, dbg, dba);
  const auto& J = p0.jacobian();
  const Eigen::Vector3d alpha = p0.alpha() + J.block<3, 3>(0, 9) * dbg + J.block<3, 3>(0, 12) * dba;
  const Eigen::Vector3d beta = p0.beta() + J.block<3, 3>(6, 9) * dbg + J.block<3, 3>(6, 12) * dba;
  const Eigen::Quaterniond gamma = p0.gamma() * ExpSO3(J.block<3, 3>(3, 9) * dbg);
  // First order: the remaining error is second order in the bias change (~1e-2 of the change).
  const double change_a = (p1.alpha() - p0.alpha()).norm(), change_b = (p1.beta() - p0.beta()).norm();
  std::printf("alpha: change %.2e, first-order error %.2e; beta: change %.2e, error %.2e; gamma error %.2e rad\n", change_a,
              (alpha - p1.alpha()).norm(), change_b, (beta - p1.beta()).norm(), LogSO3(gamma.conjugate() * p1.gamma()).norm());
  EXPECT_LT((alpha - p1.alpha()).norm(), 0.02 * change_a);
  EXPECT_LT((beta - p1.beta()).norm(), 0.02 * change_b);
  EXPECT_LT(LogSO3(gamma.conjugate() * p1.gamma()).norm(), 2e-5);
}

TEST(Preintegration, CovarianceMatchesMonteCarlo) {
  sim::TrajectoryOptions o;
  auto traj = sim::Trajectory::Create(o);
  ASSERT_TRUE(traj.ok());
  const ImuNoise n = Noise();
  std::mt19937 rng(3);
  std::normal_distribution<double> N(0, 1);
  const int runs = 400;
  std::vector<Eigen::Matrix<double, 9, 1>> errs;
  const Preintegration ref = IntegrateTrajectory(*traj, 10, 10.3, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  for (int r = 0; r < runs; ++r) {
    auto meas = [&](double t, Eigen::Vector3d* g, Eigen::Vector3d* a) {
      const sim::KinematicState k = traj->State(t);
      *g = k.omega_body + n.gyroscope_noise_density / std::sqrt(0.002) * Eigen::Vector3d(N(rng), N(rng), N(rng));
      *a = k.q_world_body.conjugate() * (k.a_world - kG) + n.accelerometer_noise_density / std::sqrt(0.002) * Eigen::Vector3d(N(rng), N(rng), N(rng));
    };
    Eigen::Vector3d g, a;
    meas(10, &g, &a);
    Preintegration p(n, g, a, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    for (int i = 1; i <= 150; ++i) {
      meas(10 + i * 0.002, &g, &a);
      p.Integrate(0.002, g, a);
    }
    Eigen::Matrix<double, 9, 1> e;
    e << p.alpha() - ref.alpha(), LogSO3(ref.gamma().conjugate() * p.gamma()), p.beta() - ref.beta();
    errs.push_back(e);
  }
  Eigen::Matrix<double, 9, 9> C = Eigen::Matrix<double, 9, 9>::Zero();
  for (const auto& e : errs) C += e * e.transpose() / runs;
  for (int i = 0; i < 9; ++i) {
    const double predicted = ref.covariance()(i, i);
    // 400 runs: the sample variance is within ~15% (3 sigma of a chi-square with 400 dof: 21%).
    EXPECT_NEAR(C(i, i) / predicted, 1.0, 0.25) << "state " << i << " predicted " << predicted << " sampled " << C(i, i);
  }
}

}  // namespace
}  // namespace omni::vio
