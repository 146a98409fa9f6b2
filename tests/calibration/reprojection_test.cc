// The calibration's reprojection costs against numeric differentiation, every model: the pose
// blocks through Ceres' manifold (left perturbations, as the solver applies them).
#include <gtest/gtest.h>

#include "../../calibration/src/reprojection.h"
#include "reference_rig.h"

namespace omni::calibration::internal {
namespace {

// d(residual)/d(tangent) numerically, for a block of `ambient` size with manifold m (or Euclidean).
Eigen::MatrixXd NumericTangentJacobian(const ceres::CostFunction& cost, std::vector<double*> params, int block, int ambient,
                                       const ceres::Manifold* m) {
  const int tangent = m ? m->TangentSize() : ambient;
  Eigen::MatrixXd J(2, tangent);
  std::vector<double> x0(params[block], params[block] + ambient), x(ambient);
  for (int i = 0; i < tangent; ++i) {
    Eigen::Vector2d r[2];
    for (int s = 0; s < 2; ++s) {
      std::vector<double> delta(tangent, 0.0);
      delta[i] = (s == 0 ? 1 : -1) * 1e-6;
      if (m) {
        m->Plus(x0.data(), delta.data(), x.data());
      } else {
        for (int k = 0; k < ambient; ++k) x[k] = x0[k] + delta[k];
      }
      std::copy(x.begin(), x.end(), params[block]);
      cost.Evaluate(params.data(), r[s].data(), nullptr);
    }
    J.col(i) = (r[0] - r[1]) / 2e-6;
  }
  std::copy(x0.begin(), x0.end(), params[block]);
  return J;
}

// The analytic Jacobian of a block times the manifold's PlusJacobian (the tangent Jacobian Ceres uses).
Eigen::MatrixXd AnalyticTangentJacobian(const ceres::CostFunction& cost, std::vector<double*> params, int block, int ambient,
                                        const ceres::Manifold* m) {
  std::vector<std::vector<double>> storage;
  std::vector<double*> jac;
  for (int size : cost.parameter_block_sizes()) {
    storage.emplace_back(2 * size);
    jac.push_back(storage.back().data());
  }
  Eigen::Vector2d r;
  EXPECT_TRUE(cost.Evaluate(params.data(), r.data(), jac.data()));
  const Eigen::Map<Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor>> J(jac[block], 2, ambient);
  if (!m) return J;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> P(ambient, m->TangentSize());
  m->PlusJacobian(params[block], P.data());
  return J * P;
}

TEST(Reprojection, CornerCostsMatchNumericDerivativesForEveryModel) {
  const Rig rig = testing::ReferenceRig();
  // One model of each type: the rig's MEI camera and fits of it.
  std::vector<std::pair<CameraModelType, Eigen::VectorXd>> models = {
      {CameraModelType::kMeiRadtan, rig.cameras[0].model->params()},
      {CameraModelType::kDoubleSphere, (Eigen::VectorXd(6) << -0.2, 0.6, 350, 352, 640, 400).finished()},
      {CameraModelType::kExtendedUnified, (Eigen::VectorXd(6) << 0.62, 1.1, 360, 362, 640, 400).finished()},
      {CameraModelType::kPinholeEquidistant, (Eigen::VectorXd(8) << 380, 382, 640, 400, 0.01, -0.02, 0.003, -0.001).finished()},
      {CameraModelType::kPinholeRadtan, (Eigen::VectorXd(8) << 380, 382, 640, 400, -0.2, 0.05, 0.001, -0.002).finished()},
  };
  const SE3 T_a(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -1, 0.4).normalized())), Eigen::Vector3d(0.1, -0.05, 0.02));
  const SE3 T_b(Eigen::Quaterniond(Eigen::AngleAxisd(2.1, Eigen::Vector3d(1, 0.2, -0.5).normalized())), Eigen::Vector3d(0.05, 0.1, 0.6));
  const PoseManifold manifold;
  for (auto& [type, k] : models) {
    ASSERT_TRUE(WithMath(type, [&](auto math) -> Status {
                  using Math = decltype(math);
                  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.02, 0.03, 0), Eigen::Vector3d(0.3, -0.1, 0), Eigen::Vector3d(-0.2, 0.25, 0)}) {
                    // The point in front of the camera (z > 0) for every model: pick T so.
                    std::array<double, 7> a = ToBlock(T_a), b = ToBlock(SE3(T_b.so3(), Eigen::Vector3d(0.05, 0.1, 0.6)));
                    Eigen::Vector2d uv;
                    if (!ProjectOnly<Math>(k.data(), FromBlock(a.data()) * (FromBlock(b.data()) * p), &uv)) continue;
                    RigCornerCost<Math> rig_cost(p, uv + Eigen::Vector2d(0.3, -0.2));
                    std::vector<double*> params = {k.data(), a.data(), b.data()};
                    for (int block = 0; block < 3; ++block) {
                      const int ambient = block == 0 ? Math::kNumParams : 7;
                      const ceres::Manifold* m = block == 0 ? nullptr : &manifold;
                      const Eigen::MatrixXd Ja = AnalyticTangentJacobian(rig_cost, params, block, ambient, m);
                      const Eigen::MatrixXd Jn = NumericTangentJacobian(rig_cost, params, block, ambient, m);
                      EXPECT_LT((Ja - Jn).norm(), 1e-5 * std::max(1.0, Jn.norm())) << ToString(type) << " rig block " << block << "\n" << Ja << "\n" << Jn;
                    }
                    CornerCost<Math> cost(p, uv);
                    std::vector<double*> p2 = {k.data(), b.data()};
                    for (int block = 0; block < 2; ++block) {
                      const int ambient = block == 0 ? Math::kNumParams : 7;
                      const ceres::Manifold* m = block == 0 ? nullptr : &manifold;
                      const Eigen::MatrixXd Ja = AnalyticTangentJacobian(cost, p2, block, ambient, m);
                      const Eigen::MatrixXd Jn = NumericTangentJacobian(cost, p2, block, ambient, m);
                      EXPECT_LT((Ja - Jn).norm(), 1e-5 * std::max(1.0, Jn.norm())) << ToString(type) << " block " << block;
                    }
                  }
                  return Status::Ok();
                }).ok());
  }
}

}  // namespace
}  // namespace omni::calibration::internal
