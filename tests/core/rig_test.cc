// Rig calibration files: every calibration in ../shared/data loads, save/load round trips, and
// malformed files get errors naming the key.
#include "omni/core/rig.h"

#include <gtest/gtest.h>

#include <fstream>

#include "omni/core/file_util.h"
#include "test_data.h"

namespace omni {
namespace {

using testing::SharedData;

struct Expected {
  std::string path;
  int cameras;
  bool imu;
  CameraModelType type = CameraModelType::kPinholeRadtan;  // Of camera 0, when cameras > 0.
  bool imu_extrinsics = false;
};

std::vector<Expected> AllCalibrationFiles() {
  using T = CameraModelType;
  return {
      {"hw/omninxt/fisheye_cams.yaml", 4, false, T::kMeiRadtan, true},
      {"hw/omninxt/imu.yaml", 0, true},
      {SharedData("reference_rig/fisheye_cams.yaml"), 4, false, T::kMeiRadtan, true},
      {SharedData("reference_rig/imu.yaml"), 0, true},
      {SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/fisheye_cams.yaml"), 4, false, T::kMeiRadtan, true},
      {SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam.yaml"), 4, false, T::kMeiRadtan, true},
      {SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam-2.yaml"), 4, false, T::kMeiRadtan, true},
      {SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam-3.yaml"), 4, false, T::kMeiRadtan, true},
      {SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam-7-inch-n3.yaml"), 4, false, T::kMeiRadtan, true},
      {SharedData("quadcam_rig/config/quadcam/stereo_calib_0_3.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam/stereo_calib_1_0.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam/stereo_calib_2_1.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam/stereo_calib_3_2.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/stereo_calib_0_1_240_320.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/stereo_calib_1_2_240_320.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/stereo_calib_2_3_240_320.yaml"), 2, false},
      {SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/stereo_calib_3_0_240_320.yaml"), 2, false},
      {SharedData("calibrations/open_vins_kalibr/euroc_mav/kalibr_imucam_chain.yaml"), 2, false, T::kPinholeRadtan, true},
      {SharedData("calibrations/open_vins_kalibr/euroc_mav/kalibr_imu_chain.yaml"), 0, true},
      {SharedData("calibrations/open_vins_kalibr/tum_vi/kalibr_imucam_chain.yaml"), 2, false, T::kPinholeEquidistant, true},
      {SharedData("calibrations/open_vins_kalibr/tum_vi/kalibr_imu_chain.yaml"), 0, true},
      {SharedData("calibrations/open_vins_kalibr/rs_t265/kalibr_imucam_chain.yaml"), 2, false, T::kPinholeEquidistant, true},
      {SharedData("calibrations/open_vins_kalibr/rs_t265/kalibr_imu_chain.yaml"), 0, true},
      {SharedData("calibrations/open_vins_kalibr/uzhfpv_indoor/kalibr_imucam_chain.yaml"), 2, false, T::kPinholeEquidistant, true},
      {SharedData("calibrations/open_vins_kalibr/uzhfpv_indoor/kalibr_imu_chain.yaml"), 0, true},
      {SharedData("calibrations/open_vins_kalibr/kaist_vio/kalibr_imucam_chain.yaml"), 2, false, T::kPinholeRadtan, true},
      {SharedData("calibrations/open_vins_kalibr/kaist_vio/kalibr_imu_chain.yaml"), 0, true},
      {SharedData("calibrations/basalt_json/euroc_ds_calib.json"), 2, true, T::kDoubleSphere, true},
      {SharedData("calibrations/basalt_json/euroc_eucm_calib.json"), 2, true, T::kExtendedUnified, true},
      {SharedData("calibrations/basalt_json/tumvi_512_ds_calib.json"), 2, true, T::kDoubleSphere, true},
      {SharedData("calibrations/basalt_json/tumvi_512_eucm_calib.json"), 2, true, T::kExtendedUnified, true},
      {SharedData("calibrations/basalt_json/t265_kb4_calib.json"), 2, true, T::kPinholeEquidistant, true},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/cameras_calibration-camchain.yaml"), 2, false, T::kMeiRadtan, false},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/imu_cameras_calibration-camchain-imucam.yaml"), 2, false, T::kMeiRadtan, true},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/imu_cameras_calibration-imu.yaml"), 0, true},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/imu.yaml"), 0, true},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/BMI055_imu_param.yaml"), 0, true},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/fisheye1.yaml"), 1, false, T::kMeiRadtan, false},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/fisheye2.yaml"), 1, false, T::kMeiRadtan, false},
      {SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/stereo_imu.yaml"), 2, false, T::kMeiRadtan, true},
      {SharedData("euroc_v1_01_micro/mav0/cam0/sensor.yaml"), 1, false, T::kPinholeRadtan, true},
      {SharedData("euroc_v1_01_micro/mav0/cam1/sensor.yaml"), 1, false, T::kPinholeRadtan, true},
      {SharedData("euroc_v1_01_micro/mav0/imu0/sensor.yaml"), 0, true},
  };
}

TEST(Rig, EveryCalibrationFileLoads) {
  OMNI_REQUIRE_DATA(SharedData("calibrations"));
  for (const Expected& e : AllCalibrationFiles()) {
    SCOPED_TRACE(e.path);
    Result<Rig> rig = LoadCalibration(e.path);
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    EXPECT_EQ(rig->num_cameras(), e.cameras);
    EXPECT_EQ(rig->imu.has_value(), e.imu);
    if (e.cameras > 0) {
      EXPECT_EQ(rig->cameras[0].model->type(), e.type);
      EXPECT_EQ(rig->HasImuExtrinsics(), e.imu_extrinsics);
    }
    if (e.imu) {
      EXPECT_TRUE(rig->imu->Validate().ok());
    }
  }
}

TEST(Rig, NonCalibrationFilesGetAClearError) {
  OMNI_REQUIRE_DATA(SharedData("quadcam_rig"));
  for (const char* f : {"quadcam_rig/config/quadcam_drone_nxt_tmp/quadcam_depth.yaml",
                        "calibrations/t265_kalibr_omni_radtan_whyscience/apriltags.yaml",
                        "euroc_v1_01_micro/mav0/body.yaml"}) {
    Result<Rig> rig = LoadCalibration(SharedData(f));
    ASSERT_FALSE(rig.ok()) << f;
    EXPECT_NE(rig.status().message().find("not a recognised calibration file"), std::string::npos)
        << rig.status().message();
  }
}

TEST(Rig, ReferenceRigGeometry) {
  Result<Rig> rig = LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_NEAR(rig->imu->update_rate_hz, 500.0, 0.0);
  EXPECT_NEAR(rig->imu->gyroscope_noise_density, 0.0001606, 0.0);
  // Four cameras at the corners, optical axes 90 deg apart: adjacent ones about 0.14-0.16 m
  // apart with a large shared field of view, opposite ones about 0.21 m apart.
  for (int i = 0; i < 4; ++i) {
    const int j = (i + 1) % 4;
    Result<SE3> T = rig->T_ci_cj(i, j);
    ASSERT_TRUE(T.ok());
    EXPECT_NEAR(T->translation().norm(), 0.15, 0.01) << i << "-" << j;
    EXPECT_NEAR(std::acos(T->rotation()(2, 2)) * 180 / M_PI, 90.0, 1.0);
    Result<double> overlap = rig->OverlapFraction(i, j, 16);
    ASSERT_TRUE(overlap.ok());
    EXPECT_GT(*overlap, 0.4);
    EXPECT_LT(*overlap, 0.8);
  }
  // The file carries both T_cam_imu and T_cn_cnm1; the two agree to a few centimetres.
  const auto consistency = rig->ExtrinsicsConsistency();
  EXPECT_EQ(consistency.size(), 3u);
  // T_ci_cj is a proper inverse pair.
  const SE3 a = *rig->T_ci_cj(0, 2), b = *rig->T_ci_cj(2, 0);
  EXPECT_LT(((a * b).Matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Rig, ChainOnlyStereoCalibrationBaseline) {
  const std::string path = SharedData("quadcam_rig/config/quadcam_drone_nxt_tmp/stereo_calib_0_1_240_320.yaml");
  OMNI_REQUIRE_DATA(path);
  Result<Rig> rig = LoadCalibration(path);
  ASSERT_TRUE(rig.ok());
  EXPECT_FALSE(rig->HasImuExtrinsics());
  Result<SE3> T = rig->T_ci_cj(1, 0);
  ASSERT_TRUE(T.ok());
  EXPECT_NEAR(T->translation().norm(), 0.143, 0.001);  // The README's 0.143 m.
}

TEST(Rig, CamodocalMatchesKalibr) {
  const std::string kalibr = SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/cameras_calibration-camchain.yaml");
  OMNI_REQUIRE_DATA(kalibr);
  Result<Rig> k = LoadCalibration(kalibr);
  ASSERT_TRUE(k.ok());
  for (int i = 0; i < 2; ++i) {
    Result<Rig> c = LoadCalibration(SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/fisheye" + std::to_string(i + 1) + ".yaml"));
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    const Eigen::VectorXd& a = k->cameras[i].model->params();
    const Eigen::VectorXd& b = c->cameras[0].model->params();
    ASSERT_EQ(a.size(), b.size());
    // camodocal files are written with 8 decimals (11 significant digits for xi and the focals).
    for (int p = 0; p < a.size(); ++p) EXPECT_NEAR(a[p], b[p], 5e-9 * std::max(1.0, std::abs(a[p]))) << p;
  }
}

TEST(Rig, BasaltExtrinsicsAgreeWithKalibr) {
  const std::string kalibr = SharedData("calibrations/open_vins_kalibr/euroc_mav/kalibr_imucam_chain.yaml");
  const std::string basalt = SharedData("calibrations/basalt_json/euroc_ds_calib.json");
  OMNI_REQUIRE_DATA(kalibr);
  Result<Rig> k = LoadCalibration(kalibr), b = LoadCalibration(basalt);
  ASSERT_TRUE(k.ok() && b.ok());
  // Two independent calibrations of the same EuRoC sensor: the camera poses in the IMU frame
  // agree to about a centimetre and a degree. Reading Basalt's T_imu_cam the wrong way round
  // would move the cameras by ~9 cm.
  for (int i = 0; i < 2; ++i) {
    const SE3 x = k->cameras[i].T_cam_imu->Inverse(), y = b->cameras[i].T_cam_imu->Inverse();
    EXPECT_LT((x.translation() - y.translation()).norm(), 0.015);
    EXPECT_LT(LogSO3(x.so3().conjugate() * y.so3()).norm() * 180 / M_PI, 1.0);
  }
  EXPECT_NEAR(b->imu->update_rate_hz, 200.0, 0.0);
}

void ExpectSameRig(const Rig& a, const Rig& b) {
  ASSERT_EQ(a.num_cameras(), b.num_cameras());
  for (int i = 0; i < a.num_cameras(); ++i) {
    const RigCamera &x = a.cameras[i], &y = b.cameras[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.model->type(), y.model->type());
    EXPECT_EQ(x.model->params(), y.model->params());  // 17 significant digits: exact.
    EXPECT_EQ(x.model->width(), y.model->width());
    EXPECT_EQ(x.model->height(), y.model->height());
    EXPECT_EQ(x.rostopic, y.rostopic);
    EXPECT_EQ(x.overlaps, y.overlaps);
    EXPECT_EQ(x.timeshift_cam_imu_s, y.timeshift_cam_imu_s);
    ASSERT_EQ(x.T_cam_imu.has_value(), y.T_cam_imu.has_value());
    if (x.T_cam_imu) {
      EXPECT_LT((x.T_cam_imu->Matrix() - y.T_cam_imu->Matrix()).cwiseAbs().maxCoeff(), 1e-15);
    }
    ASSERT_EQ(x.T_cn_cnm1.has_value(), y.T_cn_cnm1.has_value());
    if (x.T_cn_cnm1) {
      EXPECT_LT((x.T_cn_cnm1->Matrix() - y.T_cn_cnm1->Matrix()).cwiseAbs().maxCoeff(), 1e-15);
    }
  }
}

TEST(Rig, SaveLoadRoundTrip) {
  const std::string dir = testing::MakeTempDir();
  std::vector<std::string> files = {"hw/omninxt/fisheye_cams.yaml"};
  if (testing::PathExists(SharedData("calibrations"))) {
    for (const Expected& e : AllCalibrationFiles()) {
      if (e.cameras > 0) files.push_back(e.path);
    }
  }
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    Result<Rig> rig = LoadCalibration(f);
    ASSERT_TRUE(rig.ok());
    const std::string out = dir + "/camchain.yaml";
    ASSERT_TRUE(SaveKalibrCamchain(*rig, out).ok());
    Result<Rig> back = LoadKalibrCamchain(out);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ExpectSameRig(*rig, *back);
    if (rig->imu) {
      ASSERT_TRUE(SaveKalibrImu(*rig->imu, dir + "/imu.yaml").ok());
      Result<ImuNoise> imu = LoadKalibrImu(dir + "/imu.yaml");
      ASSERT_TRUE(imu.ok()) << imu.status().ToString();
      EXPECT_EQ(imu->accelerometer_noise_density, rig->imu->accelerometer_noise_density);
      EXPECT_EQ(imu->gyroscope_random_walk, rig->imu->gyroscope_random_walk);
      EXPECT_EQ(imu->update_rate_hz, rig->imu->update_rate_hz);
    }
  }
}

// Writes `text` to a file and loads it as a camchain; returns the error message ("" if it loaded).
std::string LoadError(const std::string& text) {
  static const std::string dir = testing::MakeTempDir();
  const std::string path = dir + "/bad.yaml";
  EXPECT_TRUE(WriteFileAtomically(path, text).ok());
  Result<Rig> rig = LoadCalibration(path);
  return rig.ok() ? "" : rig.status().message();
}

const char* kGoodCam =
    "cam0:\n"
    "  camera_model: pinhole\n"
    "  intrinsics: [400, 400, 320, 240]\n"
    "  distortion_model: radtan\n"
    "  distortion_coeffs: [0.01, 0, 0, 0]\n"
    "  resolution: [640, 480]\n";

TEST(Rig, MalformedFilesNameTheKey) {
  ASSERT_EQ(LoadError(kGoodCam), "");
  auto expect = [](const std::string& text, const std::string& needle) {
    const std::string msg = LoadError(text);
    EXPECT_NE(msg.find(needle), std::string::npos) << "message: '" << msg << "' should contain '" << needle << "'";
  };
  expect("cam0:\n  camera_model: pinhole\n  distortion_model: radtan\n  distortion_coeffs: [0,0,0,0]\n  resolution: [640, 480]\n",
         "'cam0.intrinsics': is required");
  expect("cam0:\n  camera_model: pinhole\n  intrinsics: [400, 400, 320]\n  distortion_model: radtan\n  distortion_coeffs: [0,0,0,0]\n  resolution: [640, 480]\n",
         "'cam0.intrinsics': pinhole takes 4 intrinsics, got 3");
  expect("cam0:\n  camera_model: pinhole\n  intrinsics: [400, 400, 320, x]\n  distortion_model: radtan\n  distortion_coeffs: [0,0,0,0]\n  resolution: [640, 480]\n",
         "'cam0.intrinsics': element 3");
  expect("cam0:\n  camera_model: pinhole\n  intrinsics: [400, 400, 320, 240]\n  distortion_model: fov\n  distortion_coeffs: [0.9]\n  resolution: [640, 480]\n",
         "distortion_model 'fov' is not supported");
  expect("cam0:\n  camera_model: pinhole\n  intrinsics: [400, 400, 320, 240]\n  distortion_model: radtan\n  distortion_coeffs: [0,0,0]\n  resolution: [640, 480]\n",
         "'cam0.distortion_coeffs': radtan takes 4 coefficients, got 3");
  expect("cam0:\n  camera_model: pinhole\n  intrinsics: [400, 400, 320, 240]\n  distortion_model: radtan\n  distortion_coeffs: [0,0,0,0]\n  resolution: [640]\n",
         "'cam0.resolution': expected [width, height]");
  expect(std::string(kGoodCam) + "  T_cam_imu:\n  - [1, 0, 0, 0]\n  - [0, 2, 0, 0]\n  - [0, 0, 1, 0]\n  - [0, 0, 0, 1]\n",
         "'cam0.T_cam_imu': rotation block is not orthonormal");
  expect(std::string(kGoodCam) + "  T_cam_imu:\n  - [1, 0, 0, 0]\n  - [0, 1, 0, 0]\n",
         "'cam0.T_cam_imu': expected 4 rows");
  expect(std::string(kGoodCam) + "  cam_overlaps: [3]\n", "'cam0.cam_overlaps': camera 3 does not exist");
  expect(std::string(kGoodCam) + "cam2:\n  camera_model: pinhole\n", "missing cam1");
  expect("cam0:\n  camera_model: pinhole\n  intrinsics: [-400, 400, 320, 240]\n  distortion_model: none\n  resolution: [640, 480]\n",
         "'fu' = -400 must be positive");
  expect("cam0: [1, 2\n", "invalid YAML");
  // The line number is part of the message.
  EXPECT_NE(LoadError("cam0:\n  camera_model: pinhole\n  intrinsics: [400, 400, 320]\n  distortion_model: none\n  resolution: [640, 480]\n")
                .find("bad.yaml:3"),
            std::string::npos);
}

TEST(Rig, MalformedImuAndBasalt) {
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/imu.yaml", "accelerometer_noise_density: -1\naccelerometer_random_walk: 0\n"
                                                     "gyroscope_noise_density: 0\ngyroscope_random_walk: 0\nupdate_rate: 200\n").ok());
  Result<ImuNoise> imu = LoadKalibrImu(dir + "/imu.yaml");
  ASSERT_FALSE(imu.ok());
  EXPECT_NE(imu.status().message().find("accelerometer_noise_density"), std::string::npos);
  ASSERT_TRUE(WriteFileAtomically(dir + "/imu2.yaml", "accelerometer_noise_density: 0.1\n").ok());
  imu = LoadKalibrImu(dir + "/imu2.yaml");
  ASSERT_FALSE(imu.ok());
  EXPECT_NE(imu.status().message().find("'accelerometer_random_walk': is required"), std::string::npos) << imu.status().message();

  ASSERT_TRUE(WriteFileAtomically(dir + "/b.json", R"({"value0": {"T_imu_cam": [{"px": 0, "py": 0, "pz": 0, "qx": 0, "qy": 0, "qz": 0, "qw": 1}],
    "intrinsics": [{"camera_type": "ds", "intrinsics": {"fx": 1, "fy": 1, "cx": 1, "cy": 1, "xi": 0.1}}], "resolution": [[640, 480]]}})").ok());
  Result<Rig> b = LoadBasaltCalib(dir + "/b.json");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("value0.intrinsics[0]"), std::string::npos) << b.status().message();
  EXPECT_NE(b.status().message().find("alpha"), std::string::npos) << b.status().message();
  ASSERT_TRUE(WriteFileAtomically(dir + "/c.json", "{\"value0\": [1, 2").ok());
  b = LoadBasaltCalib(dir + "/c.json");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("invalid JSON"), std::string::npos);
  EXPECT_FALSE(LoadCalibration(dir + "/does_not_exist.yaml").ok());
}

// A camchain whose T_cn_cnm1 block contradicts its T_cam_imu (D2SLAM's quadcam files, by over
// 100 deg): a warning by default, an error naming the camera and the file with strict; Kalibr's own
// few-centimetre disagreements (the reference rig: up to 2.9 cm, 0.5 deg) pass.
TEST(Rig, ContradictingChainIsWarnedOrRefused) {
  Result<Rig> rig = LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml");
  ASSERT_TRUE(rig.ok());
  EXPECT_EQ(rig->ExtrinsicsConsistency().size(), 3u);
  EXPECT_TRUE(rig->ExtrinsicsContradictions().empty());
  EXPECT_TRUE(CheckRigExtrinsics(*rig, "ref.yaml", /*strict=*/true).ok());
  Rig bad = *rig;
  bad.cameras[2].T_cn_cnm1 = SE3(ExpSO3(Eigen::Vector3d(0, 0, 2.0)), Eigen::Vector3d(0.1, 0, 0)) * *bad.cameras[2].T_cn_cnm1;
  const std::vector<std::string> lines = bad.ExtrinsicsContradictions();
  ASSERT_EQ(lines.size(), 1u);  // cam3's own block is relative to cam2: unaffected.
  EXPECT_NE(lines[0].find("cam2"), std::string::npos) << lines[0];
  EXPECT_TRUE(CheckRigExtrinsics(bad, "bad.yaml", /*strict=*/false).ok());
  const Status s = CheckRigExtrinsics(bad, "bad.yaml", /*strict=*/true);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("bad.yaml"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("cam2"), std::string::npos) << s.message();
  // Just inside and outside the tolerance (5 cm).
  Rig near = *rig;
  near.cameras[1].T_cn_cnm1 = SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.03, 0, 0)) * *near.cameras[1].T_cn_cnm1;
  EXPECT_TRUE(near.ExtrinsicsContradictions().empty());
  near.cameras[1].T_cn_cnm1 = SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.06, 0, 0)) * *near.cameras[1].T_cn_cnm1;
  EXPECT_EQ(near.ExtrinsicsContradictions().size(), 1u);

  const std::string d2slam = SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam.yaml");
  if (testing::PathExists(d2slam)) {
    Result<Rig> q = LoadCalibration(d2slam);
    ASSERT_TRUE(q.ok());
    EXPECT_EQ(q->ExtrinsicsContradictions().size(), 3u);
  }
}

}  // namespace
}  // namespace omni
