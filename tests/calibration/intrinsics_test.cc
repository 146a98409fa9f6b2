#include "omni/calibration/intrinsics.h"
#include "omni/calibration/rig_comparison.h"

#include <gtest/gtest.h>

#include <random>

#include "omnidir_fit.h"
#include "projected_recording.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::calibration {
namespace {

using testing::OmnidirCalibrate;
using testing::OpenCvFit;
using testing::RandomPose;

// The corners a camera sees of the target at T (inside the image, 5 px from its border), with
// Gaussian noise.
TargetObservation Observe(const CalibrationTarget& t, const CameraModel& cam, const SE3& T, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, sigma);
  TargetObservation o;
  for (int id = 0; id < t.NumPoints(); ++id) {
    const Eigen::Vector3d p = T * t.Point(id);
    Eigen::Vector2d uv;
    if (p.z() < -0.3 * p.norm() || !cam.Project(p, &uv) || !cam.InImage(uv, 5)) continue;  // The board seen from the front only.
    o.ids.push_back(id);
    o.corners.push_back(uv + Eigen::Vector2d(n(rng), n(rng)));
  }
  o.tags = static_cast<int>(o.ids.size() / 4);
  return o;
}

CameraViews MakeViews(const CalibrationTarget& t, const CameraModel& cam, int n, double sigma, uint64_t seed, std::vector<SE3>* truth = nullptr) {
  std::mt19937_64 rng(seed);
  CameraViews v;
  v.width = cam.width();
  v.height = cam.height();
  for (int i = 0; i < n; ++i) {
    const SE3 T = RandomPose(t, rng, 1.75);
    v.views.push_back(Observe(t, cam, T, sigma, rng));
    v.t_ns.push_back(i * 50'000'000LL);
    if (truth) truth->push_back(T);
  }
  return v;
}

TEST(Intrinsics, MeiFromNoGuessMatchesTheTrueModel) {
  const Rig rig = testing::ReferenceRig();
  ASSERT_FALSE(rig.cameras.empty());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  for (const auto& [w, h] : {std::pair{640, 400}, std::pair{1280, 800}}) {
    Result<std::unique_ptr<CameraModel>> cam = rig.cameras[1].model->Scaled(w, h);
    ASSERT_TRUE(cam.ok());
    const double sigma = 0.1 * w / 640.0;
    const CameraViews views = MakeViews(t, **cam, 100, sigma, 3);
    Result<IntrinsicsResult> r = CalibrateIntrinsics(t, views);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    double rms = 0;
    Eigen::Vector2d where;
    // Over the field of view that the views cover (their corners reach 107 deg off the axis).
    const double worst = MaxProjectionDifference(**cam, *r->model, 8, &rms, &where, 105 * M_PI / 180);
    Eigen::Vector3d ray;
    (*cam)->Unproject(where, &ray);
    std::cout << "  worst at " << where.transpose() << ", " << std::acos(ray.z()) * 180 / M_PI << " deg off the axis\n";
    std::cout << w << "x" << h << ": " << r->BriefReport() << "\n  true " << (*cam)->Summary() << "\n  projection difference rms " << rms << " px, max "
              << worst << " px (initial focal " << r->initial_focal_px << ", " << r->iterations << " iterations)\n";
    for (const ViewFit& v : r->views)
      if (!v.used) std::cout << "  view at " << v.t_ns * 1e-9 << " s not used: " << v.why_not << "\n";
    EXPECT_LT(r->rms_px, 1.5 * sigma);  // The rms of 2-D errors of sigma per axis is sqrt(2) sigma.
    EXPECT_LT(worst, 0.1);
    EXPECT_EQ(r->dropped_views, 0);
  }
}

// The same corners through OpenCV's MEI calibration (cv::omnidir::calibrate, no skew): OmniKit's
// result at least as close to the true model, and its rms over the views OpenCV used no higher.
TEST(Intrinsics, AtLeastAsGoodAsOpenCvOmnidir) {
  const Rig rig = testing::ReferenceRig();
  ASSERT_FALSE(rig.cameras.empty());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  for (const auto& [w, h] : {std::pair{640, 400}, std::pair{1280, 800}}) {
    Result<std::unique_ptr<CameraModel>> cam = rig.cameras[2].model->Scaled(w, h);
    ASSERT_TRUE(cam.ok());
    const CameraViews views = MakeViews(t, **cam, 30, 0.1 * w / 640.0, 11);
    Result<IntrinsicsResult> r = CalibrateIntrinsics(t, views);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    const OpenCvFit cvfit = OmnidirCalibrate(t, views);
    ASSERT_TRUE(cvfit.model);
    double sum2 = 0;
    int n = 0;
    for (int i : cvfit.views) {
      ASSERT_TRUE(r->views[i].used) << i;
      sum2 += r->views[i].rms_px * r->views[i].rms_px * r->views[i].corners;
      n += r->views[i].corners;
    }
    const double ours_rms = std::sqrt(sum2 / n);
    double rms = 0, cv_rms = 0;
    const double worst = MaxProjectionDifference(**cam, *r->model, 8, &rms, nullptr, 105 * M_PI / 180);
    const double cv_worst = MaxProjectionDifference(**cam, *cvfit.model, 8, &cv_rms, nullptr, 105 * M_PI / 180);
    std::cout << w << "x" << h << ": OmniKit rms " << ours_rms << " px over OpenCV's " << cvfit.views.size() << " views (" << r->rms_px << " over its own "
              << r->used_views << "), projection difference to the truth rms " << rms << " max " << worst << " px\n  cv::omnidir::calibrate rms " << cvfit.rms
              << " px, projection difference rms " << cv_rms << " max " << cv_worst << " px\n";
    EXPECT_LE(worst, cv_worst);
    EXPECT_LE(ours_rms, cvfit.rms * 1.001);
  }
}

TEST(Intrinsics, EveryModelFitsAFisheye) {
  const Rig rig = testing::ReferenceRig();
  ASSERT_FALSE(rig.cameras.empty());
  Result<std::unique_ptr<CameraModel>> cam = rig.cameras[0].model->Scaled(640, 400);
  ASSERT_TRUE(cam.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  const CameraViews views = MakeViews(t, **cam, 40, 0.1, 5);
  for (CameraModelType m : {CameraModelType::kDoubleSphere, CameraModelType::kExtendedUnified, CameraModelType::kPinholeEquidistant}) {
    IntrinsicsOptions o;
    o.model = m;
    Result<IntrinsicsResult> r = CalibrateIntrinsics(t, views, o);
    ASSERT_TRUE(r.ok()) << ToString(m) << ": " << r.status().ToString();
    double rms = 0;
    MaxProjectionDifference(**cam, *r->model, 8, &rms);
    std::cout << r->BriefReport() << "; projection difference rms " << rms << " px (initial focal " << r->initial_focal_px << ", " << r->iterations
              << " iterations)\n";
    // Another model of a MEI lens: not exact, but a fraction of a pixel (Usenko et al. report the
    // same for DS/EUCM/KB4 on real fisheyes).
    EXPECT_LT(r->rms_px, 0.5) << ToString(m);
  }
}

TEST(Intrinsics, OutlierViewsAreDroppedAndListed) {
  const Rig rig = testing::ReferenceRig();
  Result<std::unique_ptr<CameraModel>> cam = rig.cameras[0].model->Scaled(640, 400);
  ASSERT_TRUE(cam.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  CameraViews views = MakeViews(t, **cam, 30, 0.1, 9);
  // Two views whose corners were moved (a mis-detection): 3 px shifts of every other corner.
  for (int i : {4, 17}) {
    for (size_t j = 0; j < views.views[i].corners.size(); j += 2) views.views[i].corners[j] += Eigen::Vector2d(3, -3);
  }
  Result<IntrinsicsResult> r = CalibrateIntrinsics(t, views);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->dropped_views, 2);
  EXPECT_FALSE(r->views[4].used);
  EXPECT_FALSE(r->views[17].used);
  EXPECT_NE(r->views[4].why_not.find("rms"), std::string::npos);
  EXPECT_LT(MaxProjectionDifference(**cam, *r->model), 0.15);
}

// One corner a junction off in many views (as the detector loses one on a grazing view, repeated
// while the rig stands still): left out and listed, the fit as without it.
TEST(Intrinsics, OutlierCornersAreLeftOutAndListed) {
  const Rig rig = testing::ReferenceRig();
  Result<std::unique_ptr<CameraModel>> cam = rig.cameras[0].model->Scaled(640, 400);
  ASSERT_TRUE(cam.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  const CameraViews clean = MakeViews(t, **cam, 30, 0.05, 9);
  CameraViews views = clean;
  std::vector<int> moved;  // Per view, the id of the corner moved (-1: none).
  for (size_t i = 0; i < views.views.size(); ++i) {
    TargetObservation& v = views.views[i];
    if (i % 2 || v.ids.size() < 20) {
      moved.push_back(-1);
      continue;
    }
    v.corners[v.ids.size() / 2] += Eigen::Vector2d(3.0, 2.5);
    moved.push_back(v.ids[v.ids.size() / 2]);
  }
  Result<IntrinsicsResult> r = CalibrateIntrinsics(t, views);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  Result<IntrinsicsResult> reference = CalibrateIntrinsics(t, clean);
  ASSERT_TRUE(reference.ok());
  int expected = 0;
  for (size_t i = 0; i < views.views.size(); ++i) {
    if (moved[i] < 0 || !r->views[i].used) continue;
    ++expected;
    EXPECT_EQ(r->views[i].outlier_ids, std::vector<int>{moved[i]}) << "view " << i;
  }
  EXPECT_GT(expected, 5);
  EXPECT_EQ(r->outlier_corners, expected);
  // With sigma 0.05 px the fit is as good as on the clean views (rms ~0.07 px: 2D of 0.05 per axis).
  EXPECT_LT(r->rms_px, 1.2 * reference->rms_px);
  EXPECT_LT(MaxProjectionDifference(**cam, *r->model), 0.1);
  std::cout << r->BriefReport() << "\n";
}

TEST(Intrinsics, TooFewViewsIsAClearError) {
  const Rig rig = testing::ReferenceRig();
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  CameraViews views = MakeViews(t, *rig.cameras[0].model, 2, 0.1, 1);
  Result<IntrinsicsResult> r = CalibrateIntrinsics(t, views);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("at least 3"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace omni::calibration
