// Virtual stereo geometry: pairs computed from the fisheye calibration alone against real Kalibr
// calibrations of the same virtual pairs, and the remap tables against the camera models.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "omni/core/file_util.h"
#include "omni/core/options_schema.h"
#include "omni/depth/batch_depth.h"
#include "omni/depth/virtual_stereo.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::depth {
namespace {

double AngleDeg(const Eigen::Matrix3d& R) { return LogSO3(Eigen::Quaterniond(R)).norm() * 180 / M_PI; }

// The reference rig is the quadcam_drone_nxt_tmp rig, whose four virtual pairs D2SLAM calibrated
// with Kalibr after reprojection to 320x240 pinhole views (cam0 = the first camera's view).
TEST(VirtualStereo, AgreesWithRealKalibrationsOfTheVirtualPairs) {
  const std::string dir = testing::SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/");
  OMNI_REQUIRE_DATA(dir + "stereo_calib_0_1_240_320.yaml");
  const Rig rig = testing::ReferenceRig();
  Result<std::vector<StereoPair>> pairs = BuildStereoPairs(rig, VirtualStereoOptions{});
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ASSERT_EQ(pairs->size(), 4u);
  const char* files[] = {"stereo_calib_0_1_240_320.yaml", "stereo_calib_1_2_240_320.yaml", "stereo_calib_2_3_240_320.yaml", "stereo_calib_3_0_240_320.yaml"};
  for (int k = 0; k < 4; ++k) {
    const StereoPair& p = (*pairs)[k];
    EXPECT_EQ(p.left_camera, k);
    EXPECT_EQ(p.right_camera, (k + 1) % 4);
    Result<Rig> cal = LoadKalibrCamchain(dir + files[k]);
    ASSERT_TRUE(cal.ok()) << cal.status().ToString();
    const SE3 T_kalibr = *cal->cameras[1].T_cn_cnm1;
    const double baseline_kalibr = T_kalibr.translation().norm();
    const double rot_diff = AngleDeg(T_kalibr.rotation().transpose() * p.T_rightvirt_leftvirt.rotation());
    const double dir_diff =
        std::acos(std::clamp(T_kalibr.translation().normalized().dot(p.T_rightvirt_leftvirt.translation().normalized()), -1.0, 1.0)) * 180 / M_PI;
    std::printf("pair %s: baseline %.4f m (Kalibr %.4f), rotation differs by %.2f deg, baseline direction by %.2f deg\n", p.Name().c_str(), p.baseline_m,
                baseline_kalibr, rot_diff, dir_diff);
    EXPECT_NEAR(p.baseline_m, baseline_kalibr, 0.01) << p.Name();
    // Kalibr's fit of the virtual views absorbs ~1 deg of fisheye model error; more means a wrong yaw or pair.
    EXPECT_LT(rot_diff, 2.0) << p.Name();
    EXPECT_LT(dir_diff, 5.0) << p.Name();
  }
}

TEST(VirtualStereo, KalibrPairCalibrationsOverrideTheGeometry) {
  const std::string dir = testing::SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/");
  OMNI_REQUIRE_DATA(dir + "stereo_calib_0_1_240_320.yaml");
  VirtualStereoOptions o;
  for (const char* f : {"stereo_calib_0_1_240_320.yaml", "stereo_calib_1_2_240_320.yaml", "stereo_calib_2_3_240_320.yaml", "stereo_calib_3_0_240_320.yaml"}) {
    o.calibrations.push_back(dir + f);
  }
  Result<std::vector<StereoPair>> pairs = BuildStereoPairs(testing::ReferenceRig(), o);
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  for (int k = 0; k < 4; ++k) {
    Result<Rig> cal = LoadKalibrCamchain(o.calibrations[k]);
    ASSERT_TRUE(cal.ok());
    const SE3 T = *cal->cameras[1].T_cn_cnm1;
    EXPECT_TRUE((*pairs)[k].from_calibration);
    EXPECT_NEAR((*pairs)[k].baseline_m, T.translation().norm(), 1e-9);
    EXPECT_LT(AngleDeg(T.rotation().transpose() * (*pairs)[k].T_rightvirt_leftvirt.rotation()), 1e-6);
  }
  o.calibrations.pop_back();
  EXPECT_FALSE(BuildStereoPairs(testing::ReferenceRig(), o).ok());
}

// A point in front of a pair lands on one rectified row, at disparity f b / z, and the remap tables
// send both rectified pixels to where the fisheye models project the point.
TEST(VirtualStereo, RectificationAndRemapTablesMatchTheCameraModels) {
  const Rig rig = testing::ReferenceRig();
  for (const char* projection : {"pinhole", "cylindrical"}) {
    VirtualStereoOptions o;
    o.projection = projection;
    Result<std::vector<StereoPair>> pairs = BuildStereoPairs(rig, o);
    ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
    Result<std::vector<SE3>> T_body_cam = CameraPosesInBody(rig, o);
    ASSERT_TRUE(T_body_cam.ok());
    double worst = 0;
    int checked = 0;
    for (const StereoPair& p : *pairs) {
      const SE3 T_body_right_rect = p.T_body_rect * SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(p.baseline_m, 0, 0));
      for (int v = 10; v < p.height; v += 23) {
        for (int u = 10; u < p.width; u += 29) {
          for (double depth : {0.7, 2.0, 6.0}) {
            const double d = p.f * p.baseline_m / depth;
            const double ur = u - d;
            if (ur < 0 || !p.left_valid.at<uint8_t>(v, u) || !p.right_valid.at<uint8_t>(v, static_cast<int>(std::floor(ur))) ||
                !p.right_valid.at<uint8_t>(v, static_cast<int>(std::ceil(ur)))) {
              continue;
            }
            const Eigen::Vector3d X_body = p.T_body_rect * (depth * p.Ray(u, v));
            // The right rectified camera sees X at (ur, v): same row.
            const Eigen::Vector3d X_right = T_body_right_rect.Inverse() * X_body;
            const Eigen::Vector3d ray_r = p.Ray(ur, v) * depth;
            EXPECT_LT((X_right - ray_r).norm(), 1e-9);
            Eigen::Vector2d uv_l, uv_r;
            ASSERT_TRUE(rig.cameras[p.left_camera].model->Project((*T_body_cam)[p.left_camera].Inverse() * X_body, &uv_l));
            ASSERT_TRUE(rig.cameras[p.right_camera].model->Project((*T_body_cam)[p.right_camera].Inverse() * X_body, &uv_r));
            const Eigen::Vector2f l = p.left_remap.Source(u, v);
            worst = std::max(worst, std::hypot(l.x() - uv_l.x(), l.y() - uv_l.y()));
            // Right map at a fractional column: interpolate the table linearly (it is smooth).
            const int u0 = static_cast<int>(std::floor(ur));
            const double a = ur - u0;
            const Eigen::Vector2f r = static_cast<float>(1 - a) * p.right_remap.Source(u0, v) + static_cast<float>(a) * p.right_remap.Source(u0 + 1, v);
            const double mx = r.x(), my = r.y();
            worst = std::max(worst, std::hypot(mx - uv_r.x(), my - uv_r.y()) - 0.05);  // Linear interpolation of the table.
            ++checked;
          }
        }
      }
    }
    std::printf("%s: %d points, worst remap error %.4f px (tables in 1/128 px)\n", projection, checked, worst);
    EXPECT_GT(checked, 300);
    EXPECT_LT(worst, 0.05);
  }
}

// Images that are not their calibration's size or type are refused by name, not read past.
TEST(VirtualStereo, RectifyRefusesImagesOfTheWrongSize) {
  Result<std::vector<StereoPair>> pairs = BuildStereoPairs(testing::ReferenceRig(), VirtualStereoOptions{});
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  const StereoPair& p = pairs->front();
  const cv::Mat good(p.left_remap.src_height(), p.left_remap.src_width(), CV_8UC1, cv::Scalar(100));
  const cv::Mat small(good.rows / 2, good.cols / 2, CV_8UC1, cv::Scalar(100));
  const cv::Mat color(good.rows, good.cols, CV_8UC3, cv::Scalar(100, 100, 100));
  cv::Mat left, right;
  ASSERT_TRUE(Rectify(p, good, good, &left, &right).ok());
  EXPECT_EQ(left.size(), cv::Size(p.width, p.height));
  EXPECT_EQ(left.at<uint8_t>(p.height / 2, p.width / 2), 100);
  const Status s = Rectify(p, good, small, &left, &right);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("camera " + std::to_string(p.right_camera)), std::string::npos) << s.message();
  EXPECT_EQ(Rectify(p, color, good, &left, &right).code(), StatusCode::kInvalidArgument);
}

TEST(VirtualStereo, BadOptionsAreRejected) {
  const Rig rig = testing::ReferenceRig();
  VirtualStereoOptions o;
  o.pairs = {0, 7};
  Result<std::vector<StereoPair>> r = BuildStereoPairs(rig, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("camera 7"), std::string::npos) << r.status().message();
  o = {};
  o.pairs = {0, 1, 2};
  EXPECT_FALSE(BuildStereoPairs(rig, o).ok());
  o = {};
  o.projection = "fisheye";
  EXPECT_FALSE(BuildStereoPairs(rig, o).ok());
  o = {};
  o.fov_deg = 190;
  EXPECT_FALSE(BuildStereoPairs(rig, o).ok());
}

TEST(DepthOptions, DumpReadsBackAndUnknownKeysAreErrors) {
  DepthConfig c;
  c.depth.sgbm.block_size = 7;
  c.mapping.tsdf.voxel_m = 0.08;
  c.depth.stereo.pairs = {0, 1};
  const std::string dir = testing::MakeTempDir();
  const std::string yaml = DumpOptionsYaml(c);
  EXPECT_NE(yaml.find("block_size: 7"), std::string::npos);
  ASSERT_TRUE(WriteFileAtomically(dir + "/d.yaml", yaml).ok());
  DepthConfig back;
  ASSERT_TRUE(LoadOptionsYaml(dir + "/d.yaml", &back).ok());
  EXPECT_EQ(back.depth.sgbm.block_size, 7);
  EXPECT_EQ(back.mapping.tsdf.voxel_m, 0.08);
  EXPECT_EQ(back.depth.stereo.pairs, (std::vector<int>{0, 1}));
  EXPECT_EQ(DumpOptionsYaml(back), yaml);
  ASSERT_TRUE(WriteFileAtomically(dir + "/bad.yaml", "sgbm:\n  blok_size: 3\n").ok());
  Status s = LoadOptionsYaml(dir + "/bad.yaml", &back);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("sgbm.blok_size"), std::string::npos) << s.message();
  ASSERT_TRUE(WriteFileAtomically(dir + "/bad2.yaml", "sgbm:\n  block_size: 4\n").ok());
  s = LoadOptionsYaml(dir + "/bad2.yaml", &back);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("block_size"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace omni::depth
