// The analytic Jacobians of the bearing factors against central differences taken on the pose
// manifold (the derivative Ceres actually uses: ambient Jacobian times the manifold's
// PlusJacobian), over random poses, extrinsics and landmarks.
#include <gtest/gtest.h>

#include <random>

#include "../../batch_vio/src/factors.h"

namespace omni::vio::internal {
namespace {

using PoseManifold = ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::EigenQuaternionManifold>;

SE3 RandomPose(std::mt19937& rng, double t_scale) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return SE3(q, t_scale * Eigen::Vector3d(n(rng), n(rng), n(rng)));
}

void ToParams(const SE3& T, double* x) {
  Eigen::Map<Eigen::Vector3d> t(x);
  Eigen::Map<Eigen::Quaterniond> q(x + 3);
  t = T.translation();
  q = T.so3();
}

// Relative error of an analytic tangent Jacobian (2 x tangent) against central differences.
double TangentError(const ceres::CostFunction& f, std::vector<double*> params, int block, const ceres::Manifold* m, int ambient, int tangent) {
  std::vector<double> J_amb(2 * ambient);
  std::vector<double*> jac(params.size(), nullptr);
  jac[block] = J_amb.data();
  double r[2];
  EXPECT_TRUE(f.Evaluate(params.data(), r, jac.data()));
  Eigen::MatrixXd J = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(J_amb.data(), 2, ambient);
  if (m) {
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> P(ambient, tangent);
    m->PlusJacobian(params[block], P.data());
    J = J * P;
  }
  Eigen::MatrixXd N(2, tangent);
  const std::vector<double> x0(params[block], params[block] + ambient);
  const double h = 1e-6;
  for (int i = 0; i < tangent; ++i) {
    double rp[2], rm[2];
    std::vector<double> xp(ambient), xm(ambient), d(tangent, 0.0);
    d[i] = h;
    if (m) {
      m->Plus(x0.data(), d.data(), xp.data());
    } else {
      xp = x0, xp[i] += h;
    }
    d[i] = -h;
    if (m) {
      m->Plus(x0.data(), d.data(), xm.data());
    } else {
      xm = x0, xm[i] -= h;
    }
    std::copy(xp.begin(), xp.end(), params[block]);
    f.Evaluate(params.data(), rp, nullptr);
    std::copy(xm.begin(), xm.end(), params[block]);
    f.Evaluate(params.data(), rm, nullptr);
    std::copy(x0.begin(), x0.end(), params[block]);
    N(0, i) = (rp[0] - rm[0]) / (2 * h), N(1, i) = (rp[1] - rm[1]) / (2 * h);
  }
  return (J - N).norm() / std::max(1.0, N.norm());
}

TEST(BearingFactor, JacobiansMatchCentralDifferences) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  PoseManifold pm;
  double worst = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const SE3 T_w_a = RandomPose(rng, 2.0), T_imu_ca = RandomPose(rng, 0.1), T_imu_co = RandomPose(rng, 0.1);
    const Eigen::Vector3d b_a = Eigen::Vector3d::Random().normalized();
    const double rho = u(rng);
    // The observing keyframe near the anchor, looking at the landmark (a realistic geometry, so
    // the bearing stays far from the antipode of b_o).
    const Eigen::Vector3d p_w = T_w_a * (T_imu_ca * (b_a / rho));
    const SE3 T_w_o = T_w_a * SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::Random().normalized())), 0.3 * Eigen::Vector3d::Random());
    Eigen::Vector3d b_o = (T_imu_co.Inverse() * (T_w_o.Inverse() * p_w)).normalized();
    b_o = (b_o + 0.01 * Eigen::Vector3d::Random()).normalized();  // A noisy observation: non-zero residual.
    BearingFactor f(b_a, b_o, T_imu_ca, T_imu_co, 300.0);
    double pa[7], po[7], r = rho;
    ToParams(T_w_a, pa), ToParams(T_w_o, po);
    std::vector<double*> params = {pa, po, &r};
    worst = std::max(worst, TangentError(f, params, 0, &pm, 7, 6));
    worst = std::max(worst, TangentError(f, params, 1, &pm, 7, 6));
    worst = std::max(worst, TangentError(f, params, 2, nullptr, 1, 1));
    // The residual helper agrees with Evaluate.
    double r1[2], r2[2];
    f.Residual(pa, po, rho, r1);
    f.Evaluate(params.data(), r2, nullptr);
    EXPECT_DOUBLE_EQ(r1[0], r2[0]);
    EXPECT_DOUBLE_EQ(r1[1], r2[1]);

    StereoBearingFactor s(b_a, b_o, T_imu_ca, T_imu_co, 300.0);
    std::vector<double*> sp = {&r};
    worst = std::max(worst, TangentError(s, sp, 0, nullptr, 1, 1));
  }
  std::printf("worst relative Jacobian error: %.2e\n", worst);
  // Central differences with h = 1e-6 on residuals of O(300) px: truncation ~h^2 |f'''| and
  // rounding ~1e-16 * 300 / 1e-6 = 3e-8 relative.
  EXPECT_LT(worst, 1e-6);
}

// The factor with the calibration estimated, in each of its layouts: every block's Jacobian
// (the extrinsics on the pose manifold; one shared block when both views are of one camera: the
// sum of both paths), and the residual equal to the fixed-calibration factor's at td = 0.
TEST(CalibratedBearingFactor, JacobiansMatchCentralDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  PoseManifold pm;
  double worst = 0;
  int layouts = 0;
  for (int mask = 0; mask < 16; ++mask) {
    CalibratedBearingFactor::Layout l;
    l.two_keyframes = mask & 1, l.extrinsics = mask & 2, l.same_camera = mask & 4, l.time_offset = mask & 8;
    if (!l.extrinsics && l.same_camera) continue;  // The same as without it.
    ++layouts;
    for (int trial = 0; trial < 40; ++trial) {
      const SE3 T_w_a = RandomPose(rng, 2.0), T_imu_ca = RandomPose(rng, 0.1);
      const SE3 T_imu_co = l.same_camera ? T_imu_ca : RandomPose(rng, 0.1);
      const Eigen::Vector3d b_a = Eigen::Vector3d::Random().normalized();
      const double rho = u(rng);
      const Eigen::Vector3d p_w = T_w_a * (T_imu_ca * (b_a / rho));
      const SE3 T_w_o = l.two_keyframes ? T_w_a * SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::Random().normalized())), 0.3 * Eigen::Vector3d::Random())
                                        : T_w_a;
      Eigen::Vector3d b_o = (T_imu_co.Inverse() * (T_w_o.Inverse() * p_w)).normalized();
      b_o = (b_o + 0.01 * Eigen::Vector3d::Random()).normalized();
      // Image velocities of ~1 rad/s tangent to their bearings, an offset of up to 20 ms.
      const Eigen::Vector3d v_a = b_a.cross(Eigen::Vector3d::Random()), v_o = b_o.cross(Eigen::Vector3d::Random());
      double td = 0.02 * (2 * u(rng) - 1);
      CalibratedBearingFactor f(b_a, v_a, b_o, v_o, T_imu_ca, T_imu_co, 300.0, l);
      double pa[7], po[7], ea[7], eo[7], r = rho;
      ToParams(l.two_keyframes ? T_w_a : SE3(), pa), ToParams(l.two_keyframes ? T_w_o : SE3(), po);
      ToParams(T_imu_ca, ea), ToParams(T_imu_co, eo);
      std::vector<double*> params;
      std::vector<const ceres::Manifold*> ms;
      if (l.two_keyframes) params.push_back(pa), params.push_back(po), ms.push_back(&pm), ms.push_back(&pm);
      params.push_back(&r), ms.push_back(nullptr);
      if (l.extrinsics) {
        params.push_back(ea), ms.push_back(&pm);
        if (!l.same_camera) params.push_back(eo), ms.push_back(&pm);
      }
      if (l.time_offset) params.push_back(&td), ms.push_back(nullptr);
      ASSERT_EQ(params.size(), f.parameter_block_sizes().size());
      for (size_t k = 0; k < params.size(); ++k) {
        worst = std::max(worst, TangentError(f, params, static_cast<int>(k), ms[k], ms[k] ? 7 : 1, ms[k] ? 6 : 1));
      }
      // At the fixed calibration and td = 0 it is the plain factor.
      const double saved_td = td;
      td = 0;
      double r1[2], r2[2];
      f.Residual(params.data(), r1);
      if (l.two_keyframes) {
        BearingFactor(b_a, b_o, T_imu_ca, T_imu_co, 300.0).Residual(pa, po, rho, r2);
      } else {
        StereoBearingFactor(b_a, b_o, T_imu_ca, T_imu_co, 300.0).Residual(rho, r2);
      }
      EXPECT_NEAR(r1[0], r2[0], 1e-9);
      EXPECT_NEAR(r1[1], r2[1], 1e-9);
      td = saved_td;
    }
  }
  EXPECT_EQ(layouts, 12);
  std::printf("worst relative Jacobian error over %d layouts: %.2e\n", layouts, worst);
  EXPECT_LT(worst, 1e-6);  // As for the plain factor.
}

}  // namespace
}  // namespace omni::vio::internal
