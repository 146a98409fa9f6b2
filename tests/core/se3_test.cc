// SO(3)/SE(3): exp/log round trips, Jacobians against numeric differentiation, interpolation.
#include "omni/core/se3.h"

#include <gtest/gtest.h>

#include <random>

namespace omni {
namespace {

std::vector<Eigen::Vector3d> TestRotations() {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Vector3d> v = {Eigen::Vector3d::Zero(), Eigen::Vector3d(1e-9, -2e-9, 0.5e-9),
                                    Eigen::Vector3d(1e-6, 0, 0), Eigen::Vector3d(0, 0, 3.14159)};
  for (int i = 0; i < 50; ++i) {
    Eigen::Vector3d axis(n(rng), n(rng), n(rng));
    v.push_back(axis.normalized() * std::uniform_real_distribution<double>(0, 3.1)(rng));
  }
  return v;
}

TEST(SO3, ExpLogRoundTrip) {
  for (const auto& phi : TestRotations()) {
    const Eigen::Quaterniond q = ExpSO3(phi);
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    EXPECT_LT((LogSO3(q) - phi).norm(), 1e-9 * std::max(1.0, phi.norm())) << phi.transpose();
    // Against Eigen's angle-axis.
    if (phi.norm() > 0) {
      const Eigen::Matrix3d R = Eigen::AngleAxisd(phi.norm(), phi.normalized()).toRotationMatrix();
      EXPECT_LT((q.toRotationMatrix() - R).cwiseAbs().maxCoeff(), 1e-12);
    }
  }
}

TEST(SO3, HatVee) {
  const Eigen::Vector3d a(0.3, -1.2, 2.0), b(-0.7, 0.1, 0.4);
  EXPECT_LT((Hat(a) * b - a.cross(b)).norm(), 1e-15);
  EXPECT_EQ(Vee(Hat(a)), a);
}

// Exp(phi + d) = Exp(phi) Exp(Jr(phi) d) to first order: compare Jr with the numeric derivative
// of Log(Exp(phi)^-1 Exp(phi + d)) with respect to d.
TEST(SO3, RightJacobianMatchesNumeric) {
  const double h = 1e-6;
  for (const auto& phi : TestRotations()) {
    if (phi.norm() > 3.0) continue;  // Log is discontinuous at pi.
    Eigen::Matrix3d Jn;
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[i] = h;
      const Eigen::Quaterniond q0 = ExpSO3(phi).conjugate();
      Jn.col(i) = (LogSO3(q0 * ExpSO3(phi + d)) - LogSO3(q0 * ExpSO3(phi - d))) / (2 * h);
    }
    EXPECT_LT((RightJacobianSO3(phi) - Jn).cwiseAbs().maxCoeff(), 1e-8) << phi.transpose();
    EXPECT_LT((RightJacobianInverseSO3(phi) * RightJacobianSO3(phi) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-9);
    // Left Jacobian: Exp(phi + d) = Exp(Jl d) Exp(phi).
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[i] = h;
      const Eigen::Quaterniond q0 = ExpSO3(phi).conjugate();
      Jn.col(i) = (LogSO3(ExpSO3(phi + d) * q0) - LogSO3(ExpSO3(phi - d) * q0)) / (2 * h);
    }
    EXPECT_LT((LeftJacobianSO3(phi) - Jn).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(SE3, ExpLogAndGroupOps) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 50; ++i) {
    Vector6d xi;
    for (int k = 0; k < 6; ++k) xi[k] = 2.0 * u(rng);
    if (xi.tail<3>().norm() > 3.0) continue;
    const SE3 T = SE3::Exp(xi);
    EXPECT_LT((T.Log() - xi).norm(), 1e-9);
    // Exp agrees with the matrix exponential of the twist's 4x4 form (checked through the
    // series: T * T^-1 = I and composition of half steps).
    const SE3 half = SE3::Exp(0.5 * xi);
    EXPECT_LT(((half * half).Matrix() - T.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(((T * T.Inverse()).Matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    EXPECT_LT((T * p - (T.Matrix() * p.homogeneous()).head<3>()).norm(), 1e-12);
  }
}

TEST(SE3, ActionJacobianMatchesNumeric) {
  const SE3 T = SE3::Exp((Vector6d() << 0.3, -0.2, 1.0, 0.4, -0.9, 0.2).finished());
  const Eigen::Vector3d p(1.5, -0.4, 2.2);
  const Eigen::Matrix<double, 3, 6> J = T.JacobianActionRightPerturbation(p);
  const double h = 1e-6;
  for (int i = 0; i < 6; ++i) {
    Vector6d d = Vector6d::Zero();
    d[i] = h;
    const Eigen::Vector3d num = ((T * SE3::Exp(d)) * p - (T * SE3::Exp(-d)) * p) / (2 * h);
    EXPECT_LT((J.col(i) - num).norm(), 1e-8) << i;
  }
}

TEST(SE3, FromMatrixValidates) {
  Eigen::Matrix4d M = SE3::Exp((Vector6d() << 1, 2, 3, 0.1, 0.2, 0.3).finished()).Matrix();
  ASSERT_TRUE(SE3::FromMatrix(M).ok());
  Eigen::Matrix4d scaled = M;
  scaled.topLeftCorner<3, 3>() *= 1.01;
  EXPECT_FALSE(SE3::FromMatrix(scaled).ok());
  Eigen::Matrix4d reflected = M;
  reflected.col(0) = -reflected.col(0);
  reflected(3, 0) = 0;
  auto r = SE3::FromMatrix(reflected);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("determinant"), std::string::npos);
  Eigen::Matrix4d bad_row = M;
  bad_row(3, 2) = 0.5;
  EXPECT_FALSE(SE3::FromMatrix(bad_row).ok());
}

TEST(SE3, Interpolation) {
  const SE3 a = SE3::Exp((Vector6d() << 0, 0, 0, 0, 0, 0.2).finished());
  const SE3 b = SE3::Exp((Vector6d() << 2, 0, 0, 0, 0, 1.2).finished());
  EXPECT_LT((Interpolate(a, b, 0.0).Matrix() - a.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((Interpolate(a, b, 1.0).Matrix() - b.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  // Geodesic: the midpoint is reached by two equal steps.
  const SE3 mid = Interpolate(a, b, 0.5);
  const SE3 step = a.Inverse() * mid;
  EXPECT_LT(((a * step * step).Matrix() - b.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  // Rotation angle splits evenly.
  const Eigen::Quaterniond qm = InterpolateSO3(a.so3(), b.so3(), 0.25);
  EXPECT_NEAR(LogSO3(a.so3().conjugate() * qm).norm(), 0.25, 1e-12);
}

}  // namespace
}  // namespace omni
