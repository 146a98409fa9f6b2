// Camera models: analytic Jacobians against central differences, project/unproject round trips
// over the whole valid domain (point space and pixel space), and the domain edges.
#include "omni/core/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "omni/core/rig.h"
#include "test_data.h"

namespace omni {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Case {
  std::string name;
  std::shared_ptr<const CameraModel> model;
};

std::shared_ptr<const CameraModel> Make(CameraModelType type, std::vector<double> p, int w, int h) {
  auto m = CameraModel::Create(type, Eigen::Map<Eigen::VectorXd>(p.data(), static_cast<Eigen::Index>(p.size())), w, h);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return std::shared_ptr<const CameraModel>(std::move(m).value());
}

// Parameter sets of the kinds met in practice (values of the order of the real calibrations in
// ../shared/data, which the *RealCalibrations tests sweep as well), plus branch-covering variants.
std::vector<Case> BuiltinCases() {
  using T = CameraModelType;
  return {
      {"mei_xi_gt_1", Make(T::kMeiRadtan, {2.078, 1124.7, 1124.9, 632.7, 327.6, -0.2117, 0.4394, 0.00154, -0.00074}, 1280, 720)},
      {"mei_xi_lt_1", Make(T::kMeiRadtan, {0.8, 420.0, 421.0, 320.0, 240.0, -0.05, 0.01, 0.0005, -0.0003}, 640, 480)},
      {"pinhole_radtan", Make(T::kPinholeRadtan, {458.654, 457.296, 367.215, 248.375, -0.2834, 0.07396, 0.000194, 1.76e-05}, 752, 480)},
      {"pinhole_radtan_folding", Make(T::kPinholeRadtan, {400.0, 400.0, 320.0, 240.0, -0.4, 0.02, 0.001, -0.001}, 640, 480)},
      {"equidistant", Make(T::kPinholeEquidistant, {282.02, 280.71, 415.96, 396.66, -0.00327, 0.05405, -0.05159, 0.01075}, 848, 800)},
      {"equidistant_small", Make(T::kPinholeEquidistant, {190.98, 190.97, 254.93, 256.90, 0.00348, 0.000715, -0.00205, 0.000203}, 512, 512)},
      {"ds_xi_neg_alpha_gt_half", Make(T::kDoubleSphere, {-0.1721, 0.5931, 158.29, 158.27, 254.96, 256.89}, 512, 512)},
      {"ds_xi_pos_alpha_lt_half", Make(T::kDoubleSphere, {0.6, 0.4, 300.0, 300.0, 320.0, 240.0}, 640, 480)},
      {"eucm_alpha_gt_half", Make(T::kExtendedUnified, {0.5903, 1.1275, 460.76, 459.41, 365.89, 249.33}, 752, 480)},
      {"eucm_alpha_lt_half", Make(T::kExtendedUnified, {0.3, 0.9, 300.0, 300.0, 320.0, 240.0}, 640, 480)},
      {"cylindrical", Make(T::kCylindrical, {320.0 / (190.0 * kPi / 180.0), 96.5, 159.5, 119.5}, 320, 240)},
  };
}

// Every camera of the real calibrations in ../shared/data (skipped where absent) and of hw/.
std::vector<Case> RealCases() {
  std::vector<Case> cases;
  const std::vector<std::string> files = {
      "hw/omninxt/fisheye_cams.yaml",
      testing::SharedData("calibrations/open_vins_kalibr/euroc_mav/kalibr_imucam_chain.yaml"),
      testing::SharedData("calibrations/open_vins_kalibr/tum_vi/kalibr_imucam_chain.yaml"),
      testing::SharedData("calibrations/open_vins_kalibr/rs_t265/kalibr_imucam_chain.yaml"),
      testing::SharedData("calibrations/open_vins_kalibr/uzhfpv_indoor/kalibr_imucam_chain.yaml"),
      testing::SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/cameras_calibration-camchain.yaml"),
      testing::SharedData("calibrations/basalt_json/euroc_ds_calib.json"),
      testing::SharedData("calibrations/basalt_json/euroc_eucm_calib.json"),
      testing::SharedData("calibrations/basalt_json/tumvi_512_ds_calib.json"),
      testing::SharedData("calibrations/basalt_json/tumvi_512_eucm_calib.json"),
      testing::SharedData("calibrations/basalt_json/t265_kb4_calib.json"),
      testing::SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam.yaml"),
  };
  for (const auto& f : files) {
    if (!testing::PathExists(f)) continue;
    Result<Rig> rig = LoadCalibration(f);
    EXPECT_TRUE(rig.ok()) << rig.status().ToString();
    if (!rig.ok()) continue;
    for (const auto& c : rig->cameras) cases.push_back({f + ":" + c.name, c.model});
  }
  return cases;
}

// Directions spread evenly over the unit sphere (Fibonacci lattice).
std::vector<Eigen::Vector3d> SphereDirections(int n) {
  std::vector<Eigen::Vector3d> dirs;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return dirs;
}

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Numeric d(uv)/d(p) by central differences; false if a perturbed point leaves the domain.
bool NumericJp(const CameraModel& m, const Eigen::Vector3d& p, double h, Eigen::Matrix<double, 2, 3>* J) {
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d pp = p, pm = p;
    pp[i] += h;
    pm[i] -= h;
    Eigen::Vector2d up, um;
    if (!m.Project(pp, &up) || !m.Project(pm, &um)) return false;
    J->col(i) = (up - um) / (2 * h);
  }
  return true;
}

bool NumericJk(const CameraModel& m, const Eigen::Vector3d& p, Eigen::MatrixXd* J) {
  J->resize(2, m.num_params());
  for (int i = 0; i < m.num_params(); ++i) {
    const double h = 1e-6 * std::max(std::abs(m.params()[i]), 1e-2);
    Eigen::VectorXd kp = m.params(), km = m.params();
    kp[i] += h;
    km[i] -= h;
    auto mp = CameraModel::Create(m.type(), kp, m.width(), m.height());
    auto mm = CameraModel::Create(m.type(), km, m.width(), m.height());
    if (!mp.ok() || !mm.ok()) return false;
    Eigen::Vector2d up, um;
    if (!(*mp)->Project(p, &up) || !(*mm)->Project(p, &um)) return false;
    J->col(i) = (up - um) / (2 * h);
  }
  return true;
}

// Sweeps 3000 directions x 3 depths. Round trip: the unprojected ray of a projected point is the
// point's direction. Tolerance: 1e-9 rad for closed forms; the iterative undistortion stops at a
// residual of 1e-12 in normalized units, which near the wide-angle edge of a fisheye (where one
// normalized unit spans < 1 rad) is also < 1e-9 rad; we allow 1e-8 rad for the iterative models to
// cover ill-conditioning at the very edge.
void SweepPoints(const Case& c) {
  const CameraModel& m = *c.model;
  const bool iterative = m.type() == CameraModelType::kPinholeRadtan || m.type() == CameraModelType::kMeiRadtan ||
                         m.type() == CameraModelType::kPinholeEquidistant;
  const double ray_tol = iterative ? 1e-8 : 1e-9;
  int valid = 0, jac_checked = 0;
  double worst_ray = 0, worst_jp = 0, worst_jk = 0;
  for (const Eigen::Vector3d& d : SphereDirections(3000)) {
    for (double depth : {0.3, 2.0, 15.0}) {
      const Eigen::Vector3d p = d * depth;
      Eigen::Vector2d uv;
      CameraModel::Jacobian2x3 Jp;
      CameraModel::JacobianParams Jk;
      if (!m.Project(p, &uv, &Jp, &Jk)) {
        Eigen::Vector2d uv2;
        EXPECT_FALSE(m.Project(p, &uv2)) << c.name << ": validity must not depend on Jacobian requests";
        continue;
      }
      ++valid;
      Eigen::Vector2d uv_plain;
      ASSERT_TRUE(m.Project(p, &uv_plain));
      EXPECT_EQ(uv_plain, uv) << c.name;
      Eigen::Vector3d ray;
      ASSERT_TRUE(m.Unproject(uv, &ray)) << c.name << " p=" << p.transpose() << " uv=" << uv.transpose();
      EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
      const double ang = Angle(ray, p);
      worst_ray = std::max(worst_ray, ang);
      EXPECT_LT(ang, ray_tol) << c.name << " p=" << p.transpose() << " uv=" << uv.transpose();

      // Central differences need the map to be smooth on the scale of the step. Next to a pole of
      // the projection (den -> 0, where uv runs off to infinity) they are not, so the numeric
      // reference is only trusted for points that land within a few image sizes of the centre.
      const bool near_image = (uv - Eigen::Vector2d(m.width() / 2.0, m.height() / 2.0)).norm() < 5.0 * (m.width() + m.height());
      Eigen::Matrix<double, 2, 3> Jp_num;
      Eigen::MatrixXd Jk_num;
      if (near_image && NumericJp(m, p, 1e-6 * depth, &Jp_num) && NumericJk(m, p, &Jk_num)) {
        ++jac_checked;
        // Central differences are accurate to ~1e-7 relative here (h^2 truncation, eps/h
        // roundoff); 1e-5 relative to the Jacobian's size leaves margin at the wide-angle edge.
        const double ep = (Jp - Jp_num).cwiseAbs().maxCoeff() / std::max(1.0, Jp.cwiseAbs().maxCoeff());
        const double ek = (Jk - Jk_num).cwiseAbs().maxCoeff() / std::max(1.0, Jk.cwiseAbs().maxCoeff());
        worst_jp = std::max(worst_jp, ep);
        worst_jk = std::max(worst_jk, ek);
        EXPECT_LT(ep, 1e-5) << c.name << " p=" << p.transpose() << "\nJ=\n" << Jp << "\nnumeric=\n" << Jp_num;
        EXPECT_LT(ek, 1e-5) << c.name << " p=" << p.transpose() << "\nJ=\n" << Jk << "\nnumeric=\n" << Jk_num;
      }
    }
  }
  EXPECT_GT(valid, 1000) << c.name << ": the valid domain should cover a good part of the sphere";
  EXPECT_GT(jac_checked, valid / 2) << c.name;
  std::printf("%-70s valid %5d  worst ray %.2e rad  J_p %.1e  J_k %.1e\n", c.name.c_str(), valid, worst_ray, worst_jp, worst_jk);
}

// Pixel-space sweep over the image and 25% beyond: every pixel that unprojects must project back
// onto itself (1e-9 px closed form, 1e-7 px iterative: a 1e-12 normalized residual times focal
// lengths up to ~1200 px, with margin).
void SweepPixels(const Case& c) {
  const CameraModel& m = *c.model;
  const bool iterative = m.type() == CameraModelType::kPinholeRadtan || m.type() == CameraModelType::kMeiRadtan ||
                         m.type() == CameraModelType::kPinholeEquidistant;
  const double px_tol = iterative ? 1e-7 : 1e-9;
  int valid = 0, in_image_valid = 0, in_image = 0;
  for (double v = -0.25 * m.height(); v <= 1.25 * m.height(); v += m.height() / 60.0) {
    for (double u = -0.25 * m.width(); u <= 1.25 * m.width(); u += m.width() / 60.0) {
      const Eigen::Vector2d uv(u, v);
      const bool inside = m.InImage(uv);
      in_image += inside;
      Eigen::Vector3d ray;
      if (!m.Unproject(uv, &ray)) continue;
      ++valid;
      in_image_valid += inside;
      EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
      Eigen::Vector2d back;
      ASSERT_TRUE(m.Project(ray, &back)) << c.name << " uv=" << uv.transpose() << " ray=" << ray.transpose();
      EXPECT_LT((back - uv).norm(), px_tol) << c.name << " uv=" << uv.transpose();
      // Any depth along the ray projects to the same pixel.
      ASSERT_TRUE(m.Project(ray * 7.5, &back));
      EXPECT_LT((back - uv).norm(), px_tol) << c.name;
    }
  }
  EXPECT_GT(valid, 100) << c.name;
  // Real calibrations and the built-in sets are fitted so that most of the image is valid.
  EXPECT_GT(in_image_valid, in_image / 2) << c.name;
}

TEST(CameraModel, BuiltinModelsPointSweep) {
  for (const auto& c : BuiltinCases()) SweepPoints(c);
}

TEST(CameraModel, BuiltinModelsPixelSweep) {
  for (const auto& c : BuiltinCases()) SweepPixels(c);
}

TEST(CameraModel, RealCalibrationsPointAndPixelSweep) {
  const auto cases = RealCases();
  ASSERT_FALSE(cases.empty());  // hw/omninxt is always in the repository.
  for (const auto& c : cases) {
    SweepPoints(c);
    SweepPixels(c);
  }
}

Eigen::Vector3d DirectionAtAngle(double theta, double azimuth = 0.3) {
  return Eigen::Vector3d(std::sin(theta) * std::cos(azimuth), std::sin(theta) * std::sin(azimuth), std::cos(theta));
}

TEST(CameraModel, MeiDomainEdgeBehindTheCamera) {
  auto cases = BuiltinCases();
  const CameraModel& m = *cases[0].model;  // xi = 2.078 > 1: valid while cos(theta) > -1/xi.
  const double xi = m.params()[0];
  const double theta_edge = std::acos(-1.0 / xi);
  EXPECT_GT(theta_edge * 180 / kPi, 118.0);  // Beyond 90 deg: points behind the camera are seen.
  EXPECT_TRUE(m.IsValidPoint(DirectionAtAngle(theta_edge - 1e-6)));
  EXPECT_FALSE(m.IsValidPoint(DirectionAtAngle(theta_edge + 1e-6)));
  EXPECT_FALSE(m.IsValidPoint(Eigen::Vector3d(0, 0, -1)));
  EXPECT_FALSE(m.IsValidPoint(Eigen::Vector3d::Zero()));
  // Round trip right at the edge: the map is singular there, so the ray error grows like
  // sqrt(residual); 1e-4 rad from the edge it is still below 1e-6 rad.
  const Eigen::Vector3d p = DirectionAtAngle(theta_edge - 1e-4);
  Eigen::Vector2d uv;
  Eigen::Vector3d ray;
  ASSERT_TRUE(m.Project(p, &uv));
  ASSERT_TRUE(m.Unproject(uv, &ray));
  EXPECT_LT(Angle(ray, p), 1e-6);
  // Pixels beyond the image of the edge circle have no preimage.
  const Eigen::Vector2d far(m.params()[3] + 20 * m.params()[1], m.params()[4]);
  EXPECT_FALSE(m.IsValidPixel(far));

  const CameraModel& m2 = *cases[1].model;  // xi = 0.8 < 1: valid while z > -xi |p|.
  const double edge2 = std::acos(-m2.params()[0]);
  EXPECT_TRUE(m2.IsValidPoint(DirectionAtAngle(edge2 - 1e-6)));
  EXPECT_FALSE(m2.IsValidPoint(DirectionAtAngle(edge2 + 1e-6)));
}

TEST(CameraModel, PinholeDomain) {
  auto cases = BuiltinCases();
  const CameraModel& m = *cases[2].model;
  EXPECT_TRUE(std::isinf(m.limits().max_r2));  // EuRoC's radtan never folds.
  EXPECT_TRUE(m.IsValidPoint(Eigen::Vector3d(0.1, -0.2, 1.0)));
  EXPECT_FALSE(m.IsValidPoint(Eigen::Vector3d(0.1, -0.2, 0.0)));
  EXPECT_FALSE(m.IsValidPoint(Eigen::Vector3d(0.1, -0.2, -1.0)));

  const CameraModel& fold = *cases[3].model;  // k1 = -0.4, k2 = 0.02 folds over.
  const double r_max = std::sqrt(fold.limits().max_r2);
  ASSERT_TRUE(std::isfinite(r_max));
  // At r_max the radial slope 1 + 3 k1 r^2 + 5 k2 r^4 equals kMinRadialSlope.
  const double k1 = -0.4, k2 = 0.02, s = r_max * r_max;
  EXPECT_NEAR(1 + 3 * k1 * s + 5 * k2 * s * s, camera_math::kMinRadialSlope, 1e-12);
  EXPECT_TRUE(fold.IsValidPoint(Eigen::Vector3d(r_max * 0.999, 0, 1)));
  EXPECT_FALSE(fold.IsValidPoint(Eigen::Vector3d(r_max * 1.001, 0, 1)));
  Eigen::Vector2d uv;
  Eigen::Vector3d ray;
  const Eigen::Vector3d p(r_max * 0.999 * 0.6, r_max * 0.999 * 0.8, 1.0);
  ASSERT_TRUE(fold.Project(p, &uv));
  ASSERT_TRUE(fold.Unproject(uv, &ray));
  EXPECT_LT(Angle(ray, p), 1e-8);
}

TEST(CameraModel, EquidistantDomainBeyondNinetyDegrees) {
  auto cases = BuiltinCases();
  const CameraModel& m = *cases[4].model;
  // The T265 fit increases monotonically well past 90 deg.
  EXPECT_GT(m.limits().max_theta, kPi / 2);
  EXPECT_TRUE(m.IsValidPoint(DirectionAtAngle(kPi / 2 + 0.1)));
  if (m.limits().max_theta < kPi - 1e-3) {
    EXPECT_TRUE(m.IsValidPoint(DirectionAtAngle(m.limits().max_theta - 1e-6)));
    EXPECT_FALSE(m.IsValidPoint(DirectionAtAngle(m.limits().max_theta + 1e-6)));
  }
  EXPECT_FALSE(m.IsValidPoint(Eigen::Vector3d(0, 0, -1)));  // theta = pi.
  // On the optical axis the special case agrees with the general formula's limit.
  Eigen::Vector2d uv_axis, uv_near;
  ASSERT_TRUE(m.Project(Eigen::Vector3d(0, 0, 2), &uv_axis));
  EXPECT_NEAR(uv_axis.x(), m.params()[2], 1e-12);
  EXPECT_NEAR(uv_axis.y(), m.params()[3], 1e-12);
  ASSERT_TRUE(m.Project(Eigen::Vector3d(1e-6, 0, 2), &uv_near));
  EXPECT_NEAR(uv_near.x() - uv_axis.x(), m.params()[0] * 1e-6 / 2, 1e-9);
}

TEST(CameraModel, DoubleSphereAndEucmEdges) {
  auto cases = BuiltinCases();
  for (int idx : {6, 7, 8, 9}) {
    const CameraModel& m = *cases[idx].model;
    // Find the edge angle by bisection on validity along a meridian and check both sides.
    double lo = 0.0, hi = kPi;
    ASSERT_TRUE(m.IsValidPoint(DirectionAtAngle(lo)));
    if (m.IsValidPoint(DirectionAtAngle(hi - 1e-9))) continue;  // Whole sphere valid.
    for (int i = 0; i < 60; ++i) {
      const double mid = 0.5 * (lo + hi);
      (m.IsValidPoint(DirectionAtAngle(mid)) ? lo : hi) = mid;
    }
    EXPECT_GT(lo, kPi / 2) << cases[idx].name << ": these fisheye models see beyond 90 deg";
    // Just inside the edge, the round trip still holds (the pixel is on the unprojection
    // domain's boundary circle).
    const Eigen::Vector3d p = DirectionAtAngle(lo - 1e-5);
    Eigen::Vector2d uv;
    Eigen::Vector3d ray;
    ASSERT_TRUE(m.Project(p, &uv));
    ASSERT_TRUE(m.Unproject(uv, &ray)) << cases[idx].name;
    EXPECT_LT(Angle(ray, p), 1e-6) << cases[idx].name;
  }
}

TEST(CameraModel, CylindricalCoversAllAzimuths) {
  auto cases = BuiltinCases();
  const CameraModel& m = *cases[10].model;
  EXPECT_TRUE(m.IsValidPoint(Eigen::Vector3d(0.0, 0.2, -1.0)));  // Straight behind.
  EXPECT_FALSE(m.IsValidPoint(Eigen::Vector3d(0.0, 1.0, 0.0)));  // The pole.
  Eigen::Vector2d uv;
  ASSERT_TRUE(m.Project(Eigen::Vector3d(1.0, 0.5, 1.0), &uv));
  // u = f_phi * atan2(x, z) + u0, v = f_y * y / sqrt(x^2 + z^2) + v0: the seed's formula.
  EXPECT_NEAR(uv.x(), m.params()[0] * kPi / 4 + m.params()[2], 1e-12);
  EXPECT_NEAR(uv.y(), m.params()[1] * 0.5 / std::sqrt(2.0) + m.params()[3], 1e-12);
  EXPECT_FALSE(m.IsValidPixel(Eigen::Vector2d(m.params()[2] + 1.01 * kPi * m.params()[0], 0)));
}

TEST(CameraModel, CreateRejectsBadParameters) {
  using T = CameraModelType;
  auto bad = [](T t, std::vector<double> p) {
    return CameraModel::Create(t, Eigen::Map<Eigen::VectorXd>(p.data(), static_cast<Eigen::Index>(p.size())), 640, 480);
  };
  EXPECT_FALSE(bad(T::kPinholeRadtan, {400, 400, 320}).ok());
  auto neg = bad(T::kPinholeRadtan, {-400, 400, 320, 240, 0, 0, 0, 0});
  ASSERT_FALSE(neg.ok());
  EXPECT_NE(neg.status().message().find("'fu'"), std::string::npos) << neg.status().message();
  EXPECT_FALSE(bad(T::kDoubleSphere, {0.1, 1.5, 300, 300, 320, 240}).ok());
  EXPECT_FALSE(bad(T::kExtendedUnified, {0.5, -1.0, 300, 300, 320, 240}).ok());
  EXPECT_FALSE(bad(T::kMeiRadtan, {-1.0, 300, 300, 320, 240, 0, 0, 0, 0}).ok());
  EXPECT_FALSE(bad(T::kCylindrical, {100, NAN, 160, 120}).ok());
  EXPECT_FALSE(CameraModel::Create(T::kCylindrical, Eigen::Vector4d(100, 100, 160, 120), 0, 240).ok());
}

TEST(CameraModel, NamesRoundTrip) {
  for (auto t : {CameraModelType::kPinholeRadtan, CameraModelType::kPinholeEquidistant, CameraModelType::kMeiRadtan,
                 CameraModelType::kDoubleSphere, CameraModelType::kExtendedUnified, CameraModelType::kCylindrical}) {
    auto back = CameraModelTypeFromString(ToString(t));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, t);
  }
  EXPECT_FALSE(CameraModelTypeFromString("fov").ok());
}

TEST(CameraModel, CloneProjectsIdentically) {
  for (const auto& c : BuiltinCases()) {
    auto copy = c.model->Clone();
    Eigen::Vector2d a, b;
    const Eigen::Vector3d p(0.2, -0.1, 1.5);
    ASSERT_EQ(c.model->Project(p, &a), copy->Project(p, &b));
    EXPECT_EQ(a, b);
  }
}

}  // namespace
}  // namespace omni
