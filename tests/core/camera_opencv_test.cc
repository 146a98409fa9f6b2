// Cross-checks of the camera models against OpenCV's implementations on real calibrations:
// cv::omnidir::projectPoints (MEI), cv::fisheye::projectPoints (equidistant), cv::projectPoints
// (radtan), to 1e-6 px.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/ccalib/omnidir.hpp>
#include <opencv2/core.hpp>

#include "omni/core/rig.h"
#include "test_data.h"

namespace omni {
namespace {

constexpr double kTolPx = 1e-6;
constexpr double kPi = 3.14159265358979323846;

// Points over the model's valid domain: directions on a Fibonacci sphere, depths 0.5 to 20 m,
// kept where our model projects them and (front_only) z > 0.
std::vector<cv::Point3d> ValidPoints(const CameraModel& m, bool front_only) {
  std::vector<cv::Point3d> pts;
  const int n = 2000;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    const double depth = 0.5 + 19.5 * ((i * 37) % n) / n;
    const Eigen::Vector3d p = depth * Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    if (front_only && p.z() <= 1e-3) continue;
    if (m.IsValidPoint(p)) pts.emplace_back(p.x(), p.y(), p.z());
  }
  return pts;
}

void Compare(const CameraModel& m, const std::vector<cv::Point3d>& pts, const std::vector<cv::Point2d>& cv_uv,
             const std::string& name) {
  ASSERT_EQ(pts.size(), cv_uv.size());
  double worst = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(m.Project(Eigen::Vector3d(pts[i].x, pts[i].y, pts[i].z), &uv));
    const double err = std::hypot(uv.x() - cv_uv[i].x, uv.y() - cv_uv[i].y);
    worst = std::max(worst, err);
    EXPECT_LT(err, kTolPx) << name << " point " << pts[i] << " ours " << uv.transpose() << " opencv " << cv_uv[i];
  }
  std::printf("%-60s %5zu points, worst |ours - opencv| = %.2e px\n", name.c_str(), pts.size(), worst);
}

// Loads each shared calibration file (skipping the test where the data is absent) and calls
// fn(model, label) for each of its cameras.
template <typename Fn>
void ForEachSharedCamera(std::initializer_list<const char*> files, const char* what, Fn fn) {
  for (const char* f : files) {
    const std::string path = testing::SharedData(f);
    if (!testing::PathExists(path)) GTEST_SKIP() << "shared test data not found: " << path;
    auto rig = LoadCalibration(path);
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    for (const auto& cam : rig->cameras) fn(*cam.model, path + ":" + cam.name + " (" + what + ")");
  }
}

cv::Matx33d K(double fu, double fv, double pu, double pv) { return {fu, 0, pu, 0, fv, pv, 0, 0, 1}; }

void CheckMei(const std::string& file) {
  auto rig = LoadCalibration(file);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  for (const auto& cam : rig->cameras) {
    const CameraModel& m = *cam.model;
    ASSERT_EQ(m.type(), CameraModelType::kMeiRadtan);
    const Eigen::VectorXd& k = m.params();
    const std::vector<cv::Point3d> pts = ValidPoints(m, /*front_only=*/false);
    ASSERT_GT(pts.size(), 1000u);
    std::vector<cv::Point2d> uv;
    cv::omnidir::projectPoints(pts, uv, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K(k[1], k[2], k[3], k[4]), k[0],
                               cv::Vec4d(k[5], k[6], k[7], k[8]));
    Compare(m, pts, uv, file + ":" + cam.name + " (omnidir)");
  }
}

TEST(CameraOpenCv, MeiMatchesOmnidirOnReferenceRig) { CheckMei("hw/omninxt/fisheye_cams.yaml"); }

TEST(CameraOpenCv, MeiMatchesOmnidirOnSharedCalibrations) {
  for (const char* f : {"calibrations/t265_kalibr_omni_radtan_whyscience/cameras_calibration-camchain.yaml",
                        "quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam.yaml"}) {
    const std::string path = testing::SharedData(f);
    OMNI_REQUIRE_DATA(path);
    CheckMei(path);
  }
}

TEST(CameraOpenCv, EquidistantMatchesFisheye) {
  ForEachSharedCamera({"calibrations/open_vins_kalibr/tum_vi/kalibr_imucam_chain.yaml",
                       "calibrations/open_vins_kalibr/rs_t265/kalibr_imucam_chain.yaml",
                       "calibrations/open_vins_kalibr/uzhfpv_indoor/kalibr_imucam_chain.yaml"},
                      "fisheye", [](const CameraModel& m, const std::string& label) {
    const Eigen::VectorXd& k = m.params();
    // cv::fisheye works on x/z, y/z: only points in front of the camera.
    const std::vector<cv::Point3d> pts = ValidPoints(m, /*front_only=*/true);
    ASSERT_GT(pts.size(), 500u);
    std::vector<cv::Point2d> uv;
    cv::fisheye::projectPoints(pts, uv, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K(k[0], k[1], k[2], k[3]),
                               cv::Vec4d(k[4], k[5], k[6], k[7]));
    Compare(m, pts, uv, label);
  });
}

TEST(CameraOpenCv, RadtanMatchesProjectPoints) {
  ForEachSharedCamera({"calibrations/open_vins_kalibr/euroc_mav/kalibr_imucam_chain.yaml",
                       "calibrations/open_vins_kalibr/kaist_vio/kalibr_imucam_chain.yaml",
                       "quadcam_rig/config/quadcam_drone_nxt_tmp/stereo_calib_0_1_240_320.yaml",
                       "euroc_v1_01_micro/mav0/cam0/sensor.yaml"},
                      "projectPoints", [](const CameraModel& m, const std::string& label) {
    const Eigen::VectorXd& k = m.params();
    // Restrict to the image and a margin: cv::projectPoints and ours agree everywhere, but far
    // outside the image pixel values reach 1e6 and 1e-6 px would be below double resolution.
    std::vector<cv::Point3d> pts;
    for (const cv::Point3d& p : ValidPoints(m, true)) {
      Eigen::Vector2d uv;
      m.Project(Eigen::Vector3d(p.x, p.y, p.z), &uv);
      if (uv.cwiseAbs().maxCoeff() < 4.0 * std::max(m.width(), m.height())) pts.push_back(p);
    }
    ASSERT_GT(pts.size(), 100u);
    std::vector<cv::Point2d> uv;
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K(k[0], k[1], k[2], k[3]),
                      cv::Vec4d(k[4], k[5], k[6], k[7]), uv);
    Compare(m, pts, uv, label);
  });
}

}  // namespace
}  // namespace omni
