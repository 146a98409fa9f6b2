#include "omni/calibration/detector.h"
#include "omni/calibration/intrinsics.h"
#include "omni/calibration/rig_comparison.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <map>
#include <random>
#include <set>

#include "omni/sim/scene.h"
#include "omni/sim/simulator.h"
#include "omnidir_fit.h"
#include "projected_recording.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::calibration {
namespace {

// A scene holding only the target (the arena far away), and one camera image of it.
struct BoardView {
  cv::Mat image;
  SE3 T_cam_target;
};

std::shared_ptr<sim::Board> MakeBoard(const CalibrationTarget& t) {
  Result<TargetImage> pic = RenderTargetImage(t, 16);
  EXPECT_TRUE(pic.ok());
  auto b = std::make_shared<sim::Board>();
  b->width = pic->width;
  b->height = pic->height;
  b->pixels = pic->pixels;
  b->metres_per_pixel = pic->metres_per_pixel;
  b->origin_px = pic->origin_px;
  return b;
}

BoardView Render(const CalibrationTarget& t, const CameraModel& cam, const SE3& T_cam_target, double noise, uint64_t seed) {
  sim::SceneOptions so;
  so.boxes = so.pillars = 0;
  so.arena_min = Eigen::Vector3d(-20, -20, -20);
  so.arena_max = Eigen::Vector3d(20, 20, 20);
  auto board = MakeBoard(t);
  board->T_world_board = SE3();  // World = target frame; the camera sits at T_cam_target^-1.
  so.board = board;
  Result<sim::Scene> scene = sim::Scene::Create(so);
  EXPECT_TRUE(scene.ok());
  sim::Renderer r(&*scene, &cam, 2);
  BoardView v;
  v.T_cam_target = T_cam_target;
  v.image = cv::Mat(cam.height(), cam.width(), CV_8UC1);
  r.Render(T_cam_target.Inverse(), v.image.data, 1.0, 2);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, noise);
  for (int i = 0; i < v.image.rows * v.image.cols; ++i) {
    v.image.data[i] = static_cast<uint8_t>(std::clamp<long>(std::lround(v.image.data[i] + n(rng)), 0, 255));
  }
  return v;
}

// The target's pose in front of a camera: `distance` along a view direction `yaw`/`pitch` off the
// axis, tilted by `tilt` about the target's own x axis.
SE3 Pose(const CalibrationTarget& t, double distance, double yaw, double pitch, double tilt) {
  const Eigen::Vector3d dir =
      (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ());
  // Target facing the camera: its z towards the camera, its y "up" (camera -y).
  Eigen::Matrix3d R;
  const Eigen::Vector3d z = -dir, x = Eigen::Vector3d::UnitY().cross(z).normalized() * -1.0, y = z.cross(x);
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  const Eigen::Matrix3d Rt = R * Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return SE3(Eigen::Quaterniond(Rt), distance * dir - Rt * t.Center());
}

TEST(Detector, FindsEveryCornerOfARenderedFisheyeViewToSubPixel) {
  const Rig rig = testing::ReferenceRig();
  ASSERT_FALSE(rig.cameras.empty());
  const CameraModel& cam = *rig.cameras[0].model;
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  struct Case {
    double distance, yaw, pitch, tilt;
    double max_rms, max_error;  // Pixels.
  };
  // On the axis, off to the side, tilted: within 0.15 px rms. Towards the edge of the field of view
  // (the grid's outer column 85-95 deg off the axis, tags squeezed to a third of their width), the
  // junctions' sub-pixel refinement on the distorted image is biased up to ~1.3 px.
  for (const Case& c : {Case{0.6, 0, 0, 0, 0.15, 0.3}, Case{0.8, -0.6, -0.5, -0.5, 0.15, 0.4}, Case{0.6, 1.1, -0.1, 0.3, 0.3, 1.5}}) {
    const BoardView v = Render(t, cam, Pose(t, c.distance, c.yaw, c.pitch, c.tilt), 2.0, 7);
    Result<TargetObservation> obs = DetectTarget(t, v.image);
    ASSERT_TRUE(obs.ok()) << obs.status().ToString();
    int visible = 0;  // Tags with all four corners in the image.
    for (int tag = 0; tag < t.NumTags(); ++tag) {
      bool in = true;
      for (int id : t.TagCorners(tag)) {
        Eigen::Vector2d uv;
        in = in && cam.Project(v.T_cam_target * t.Point(id), &uv) && cam.InImage(uv, 8);
      }
      visible += in;
      if (in && std::find(obs->ids.begin(), obs->ids.end(), t.TagCorners(tag)[0]) == obs->ids.end()) {
        Eigen::Vector2d uv;
        cam.Project(v.T_cam_target * t.Center(), &uv);
        std::cout << "  tag " << tag << " in view but not detected (target centre at " << uv.transpose() << ")\n";
      }
    }
    EXPECT_GE(obs->tags, visible) << c.distance << " " << c.yaw;
    EXPECT_EQ(obs->ids.size(), 4u * obs->tags);
    double sum2 = 0, worst = 0;
    for (size_t i = 0; i < obs->ids.size(); ++i) {
      Eigen::Vector2d uv;
      ASSERT_TRUE(cam.Project(v.T_cam_target * t.Point(obs->ids[i]), &uv));
      const double e = (uv - obs->corners[i]).norm();
      sum2 += e * e;
      worst = std::max(worst, e);
    }
    const double rms = std::sqrt(sum2 / std::max<size_t>(1, obs->ids.size()));
    std::cout << "view " << c.distance << "/" << c.yaw << ": " << obs->tags << " tags (" << obs->tags_from_completion << " by completion), corner rms " << rms
              << " px, worst " << worst << " px\n";
    EXPECT_LT(rms, c.max_rms);
    EXPECT_LT(worst, c.max_error);
    // Refined again in undistorted views through the camera's model: the edge's bias goes.
    const TargetObservation refined = RefineCornersUndistorted(t, v.image, *obs, cam);
    double sum2r = 0, worst_r = 0;
    for (size_t i = 0; i < refined.ids.size(); ++i) {
      Eigen::Vector2d uv;
      ASSERT_TRUE(cam.Project(v.T_cam_target * t.Point(refined.ids[i]), &uv));
      const double e = (uv - refined.corners[i]).norm();
      sum2r += e * e;
      worst_r = std::max(worst_r, e);
    }
    const double rms_r = std::sqrt(sum2r / std::max<size_t>(1, refined.ids.size()));
    std::cout << "  refined in undistorted views: rms " << rms_r << " px, worst " << worst_r << " px\n";
    EXPECT_LT(rms_r, 0.06);  // Measured 0.016-0.030 px with the junction fit (0.05-0.08 without).
    EXPECT_LT(worst_r, 0.2);
  }
}

TEST(Detector, EmptyImageAndNoTargetAreNotErrors) {
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  cv::Mat grey(400, 640, CV_8UC1, cv::Scalar(128));
  Result<TargetObservation> obs = DetectTarget(t, grey);
  ASSERT_TRUE(obs.ok());
  EXPECT_TRUE(obs->empty());
  EXPECT_FALSE(DetectTarget(t, cv::Mat()).ok());
  EXPECT_FALSE(DetectTarget(t, cv::Mat(10, 10, CV_8UC3)).ok());
}

// 640x400 views (3-4 px cells on the target) with image noise 2, half of them towards the edge of
// the field of view (70-95 deg off the axis): the corners refined in undistorted views with the
// junction fit against the gradient refinement alone, both against the true projections; then
// the tags the first pass missed, looked for through the model.
TEST(Detector, JunctionFitAndTagsThroughTheModelOnNoisySmallCellViews) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CameraModel& cam = *rig->cameras[0].model;
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  double sum_grad = 0, sum_fit = 0, sum_added = 0, worst_added = 0;
  size_t n = 0, n_added = 0;
  int visible = 0, detected = 0, added = 0;
  auto error = [&](const SE3& T_cam_target, int id, const Eigen::Vector2d& corner) {
    Eigen::Vector2d uv;
    EXPECT_TRUE(cam.Project(T_cam_target * t.Point(id), &uv));
    return (uv - corner).norm();
  };
  for (int i = 0; i < 12; ++i) {
    const double yaw = i % 2 ? 0.9 * u(rng) : (u(rng) > 0 ? 1 : -1) * (1.25 + 0.4 * std::abs(u(rng)));
    const SE3 pose = Pose(t, 0.7 + 0.3 * u(rng), yaw, 0.6 * u(rng), 0.5 * u(rng));
    const BoardView v = Render(t, cam, pose, 2.0, 100 + i);
    Result<TargetObservation> obs = DetectTarget(t, v.image);
    ASSERT_TRUE(obs.ok());
    for (int tag = 0; tag < t.NumTags(); ++tag) {
      bool in = true;
      for (int id : t.TagCorners(tag)) {
        Eigen::Vector2d uv;
        const Eigen::Vector3d p = v.T_cam_target * t.Point(id);
        in = in && p.z() > 0 && cam.Project(p, &uv) && cam.InImage(uv, 4);
      }
      visible += in;
    }
    if (obs->empty()) continue;
    detected += obs->tags;
    const TargetObservation grad = RefineCornersUndistorted(t, v.image, *obs, cam, 1.5, false);
    const TargetObservation fit = RefineCornersUndistorted(t, v.image, *obs, cam, 1.5, true);
    // Both refinements leave out the same corners (those the first pass lost): compared over the
    // corners both kept.
    std::map<int, Eigen::Vector2d> by_id;
    for (size_t k = 0; k < fit.ids.size(); ++k) by_id[fit.ids[k]] = fit.corners[k];
    for (size_t k = 0; k < grad.ids.size(); ++k) {
      auto it = by_id.find(grad.ids[k]);
      if (it == by_id.end()) continue;
      sum_grad += std::pow(error(v.T_cam_target, grad.ids[k], grad.corners[k]), 2);
      sum_fit += std::pow(error(v.T_cam_target, it->first, it->second), 2);
      ++n;
    }
    int more_tags = 0;
    const TargetObservation more = DetectTagsThroughModel(t, v.image, fit, cam, {}, &more_tags);
    EXPECT_EQ(more.tags, fit.tags + more_tags);
    EXPECT_EQ(more.ids.size(), fit.ids.size() + 4u * more_tags);
    EXPECT_TRUE(std::is_sorted(more.ids.begin(), more.ids.end()));
    added += more_tags;
    const std::set<int> had(obs->ids.begin(), obs->ids.end());
    for (size_t k = 0; k < more.ids.size(); ++k) {
      if (had.count(more.ids[k])) continue;
      const double e = error(v.T_cam_target, more.ids[k], more.corners[k]);
      sum_added += e * e, worst_added = std::max(worst_added, e), ++n_added;
    }
  }
  ASSERT_GT(n, 0u);
  const double rms_grad = std::sqrt(sum_grad / n), rms_fit = std::sqrt(sum_fit / n);
  std::cout << n << " corners: gradient refinement rms " << rms_grad << " px, with the junction fit " << rms_fit << " px; tags: " << visible
            << " in the images, " << detected << " detected, " << added << " more through the model (corners rms "
            << std::sqrt(sum_added / std::max<size_t>(1, n_added)) << ", worst " << worst_added << " px)\n";
  // Measured 0.115 against 0.035 px (seed 5): the fit uses the whole clean neighbourhood.
  EXPECT_LT(rms_fit, 0.6 * rms_grad);
  EXPECT_LT(rms_fit, 0.08);
  // The first pass leaves a few tags at the edge (measured 5 of 314); the model finds some (3), each
  // to its true corners (a wrong tag or a corner a cell off would be >= 3 px off).
  EXPECT_GE(added, 1);
  EXPECT_LE(detected + added, visible + 2);  // The prediction's "in the image" is the estimate's.
  EXPECT_LT(worst_added, 0.15);
}

// From rendered views alone, no intrinsics given, at both resolutions the issue names: detect,
// fit, refine the corners in undistorted views through the fit and look for the tags the first
// pass missed, fit again from the first; the result against the true model. (The rig pipeline's
// intrinsics stage on one camera, without a recording.)
TEST(Detector, RenderedViewsCalibrateTheCameraFromNoGuess) {
  const Rig full = testing::ReferenceRig();
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  for (const auto& [w, h] : {std::pair{640, 400}, std::pair{1280, 800}}) {
    Result<Rig> rig = sim::RenderedRig(full, w, h);
    ASSERT_TRUE(rig.ok());
    const CameraModel& cam = *rig->cameras[0].model;
    std::mt19937_64 rng(w);
    CameraViews views;
    views.width = w;
    views.height = h;
    std::vector<cv::Mat> images;
    for (int i = 0; i < 40; ++i) {
      // Views up to 83 deg off the axis (the target's far corners beyond 100 deg), noise 2.
      const BoardView v = Render(t, cam, testing::RandomPose(t, rng, 1.45), 2.0, 200 + i);
      Result<TargetObservation> obs = DetectTarget(t, v.image);
      ASSERT_TRUE(obs.ok());
      views.t_ns.push_back(i);
      views.views.push_back(*obs);
      images.push_back(v.image);
    }
    Result<IntrinsicsResult> first = CalibrateIntrinsics(t, views);
    ASSERT_TRUE(first.ok()) << first.status().ToString();
    CameraViews refined = views;
    int added = 0;
    for (size_t i = 0; i < views.views.size(); ++i) {
      if (views.views[i].empty()) continue;
      int more = 0;
      refined.views[i] = RefineCornersUndistorted(t, images[i], views.views[i], *first->model);
      refined.views[i] = DetectTagsThroughModel(t, images[i], refined.views[i], *first->model, {}, &more);
      added += more;
    }
    IntrinsicsOptions io;
    io.initial = std::shared_ptr<const CameraModel>(first->model->Clone());
    Result<IntrinsicsResult> second = CalibrateIntrinsics(t, refined, io);
    ASSERT_TRUE(second.ok()) << second.status().ToString();
    double rms_first = 0, rms_100 = 0, rms_all = 0;
    const double max_first = MaxProjectionDifference(cam, *first->model, 8, &rms_first, nullptr, 100 * M_PI / 180);
    const double max_100 = MaxProjectionDifference(cam, *second->model, 8, &rms_100, nullptr, 100 * M_PI / 180);
    const double max_all = MaxProjectionDifference(cam, *second->model, 8, &rms_all);
    std::cout << w << "x" << h << ": first fit " << first->BriefReport() << "; vs truth rms " << rms_first << " max " << max_first
              << " px (100 deg)\n  refined (" << added << " tags added through the model): " << second->BriefReport() << "; vs truth rms " << rms_100 << " max "
              << max_100 << " px (100 deg), whole image rms " << rms_all << " max " << max_all << " px\n";
    // The figures: reprojection rms <= 0.2 px, projections within 0.1 px of the true
    // model's over the whole valid image. Measured 0.043 px and 0.074 px at most (640x400), 0.019
    // px and 0.044 px (1280x800); the first fit, on corners refined on the distorted images, was
    // 0.31 and 0.11 px rms from the truth.
    EXPECT_LT(second->rms_px, 0.2);
    EXPECT_LT(max_all, 0.1);
    EXPECT_LT(rms_100, rms_first);

    // The same detections (the corners OmniKit's fit used: refined, outliers out) through OpenCV's
    // MEI calibration: OmniKit at least as close to the truth, its rms over the views OpenCV kept
    // no higher than OpenCV's.
    CameraViews used = refined;
    for (size_t i = 0; i < used.views.size(); ++i) {
      const std::vector<int>& out = second->views[i].outlier_ids;
      used.views[i] = used.views[i].Filtered([&](size_t k) { return std::find(out.begin(), out.end(), used.views[i].ids[k]) == out.end(); });
    }
    const testing::OpenCvFit cvfit = testing::OmnidirCalibrate(t, used);
    ASSERT_TRUE(cvfit.model);
    double sum2 = 0;
    size_t n = 0;
    for (int i : cvfit.views) {
      if (!second->views[i].used) continue;
      for (size_t k = 0; k < used.views[i].ids.size(); ++k) {
        Eigen::Vector2d uv;
        ASSERT_TRUE(second->model->Project(second->views[i].T_cam_target * t.Point(used.views[i].ids[k]), &uv));
        sum2 += (uv - used.views[i].corners[k]).squaredNorm();
        ++n;
      }
    }
    const double ours_on_theirs = std::sqrt(sum2 / std::max<size_t>(1, n));
    double cv_rms_all = 0, cv_rms_100 = 0;
    const double cv_max_all = MaxProjectionDifference(cam, *cvfit.model, 8, &cv_rms_all);
    const double cv_max_100 = MaxProjectionDifference(cam, *cvfit.model, 8, &cv_rms_100, nullptr, 100 * M_PI / 180);
    std::cout << "  cv::omnidir::calibrate on the same corners: rms " << cvfit.rms << " px over " << cvfit.views.size()
              << " views (OmniKit there: " << ours_on_theirs << " px); vs truth rms " << cv_rms_100 << " max " << cv_max_100
              << " px (100 deg), whole image rms " << cv_rms_all << " max " << cv_max_all << " px\n";
    // Closeness to the truth: the rms difference of the projections and their worst pixel, within
    // 100 deg and over the whole image. (Measured: 640x400 0.062 / 0.074 px against OpenCV's
    // 0.066 / 0.079; 1280x800, OpenCV on 21 of the 38 views, worst pixel 0.011 against 0.013 px
    // within 100 deg and 0.024 against 0.039 px over the whole image.)
    EXPECT_LE(rms_100, cv_rms_100);
    EXPECT_LE(rms_all, cv_rms_all);
    EXPECT_LE(max_100, cv_max_100);
    EXPECT_LE(max_all, cv_max_all);
    EXPECT_LE(ours_on_theirs, cvfit.rms * 1.001);
  }
}

// The real frame of the reference platform: a 6 x 6 Kalibr AprilGrid, every tag in view (counted
// by eye: 36).
TEST(Detector, RealQuadcamFrame) {
  const std::string path = testing::SharedData("quadcam_rig/sample_data/fisheye.jpg");
  if (!testing::PathExists(path)) GTEST_SKIP() << path << " absent";
  const cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(img.empty());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  Result<TargetObservation> obs = DetectTarget(t, img);
  ASSERT_TRUE(obs.ok());
  std::cout << obs->tags << " tags (" << obs->tags_from_completion << " by grid completion)\n";
  EXPECT_GE(obs->tags, 33);  // 90% of 36.
  // From the intrinsics of the rig's 1280x800 cameras (which camera took the frame is not recorded:
  // the best of the four), the target's pose and then intrinsics and pose on this one view.
  const std::string rig_file = testing::SharedData("quadcam_rig/config/quadcam/quad_cam_calib-camchain-imucam.yaml");
  if (!testing::PathExists(rig_file)) GTEST_SKIP() << rig_file << " absent";
  Result<Rig> rig = LoadCalibration(rig_file);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  double best = 1e9, best_fit = 1e9;
  int dropped = -1;
  for (const RigCamera& c : rig->cameras) {
    double rms = 0;
    if (!EstimateTargetPose(t, *obs, *c.model, &rms).ok()) continue;
    best = std::min(best, rms);
    // As the calibration does: fit, refine the corners in undistorted views through the fit, fit again.
    Result<SingleViewFit> fit = FitSingleView(t, *obs, *c.model);
    if (!fit.ok()) continue;
    const TargetObservation refined = RefineCornersUndistorted(t, img, *obs, *fit->model);
    Result<SingleViewFit> again = FitSingleView(t, refined, *fit->model);
    if (again.ok() && again->rms_px < best_fit) best_fit = again->rms_px, dropped = again->outlier_corners;
  }
  std::cout << "pose only: " << best << " px rms; intrinsics and pose: " << best_fit << " px rms (corners more than 3 px off left out: " << dropped << ")\n";
  EXPECT_LT(best_fit, 1.0);
  EXPECT_LE(dropped, 4);  // Of ~136.
}

}  // namespace
}  // namespace omni::calibration
