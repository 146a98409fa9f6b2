#pragma once
// Per-camera intrinsics from target observations, for every camera model OmniKit has.
//
// Initialisation needs no guess: the principal point starts at the image centre and the model at
// MEI with xi = 1 and no distortion (a stereographic-like fisheye), whose one unknown, the focal
// length, is swept per view (each view's target pose from a homography on the unprojected
// corners, scored by its median reprojection error); the views' median focal length starts a
// bundle adjustment of the MEI intrinsics and every view's target pose (Ceres, analytic Jacobians
// from camera_models.h, Huber loss). Views whose error stays far above the others' are dropped
// and listed, and the adjustment runs again. Another model starts from the MEI result: its
// parameters are fitted to the MEI projection of rays over the image, then adjusted on the
// corners the same way.

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "omni/calibration/detector.h"
#include "omni/calibration/error_stats.h"
#include "omni/calibration/target.h"
#include "omni/core/camera.h"
#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"

namespace omni::calibration {

// One camera's views of the target.
struct CameraViews {
  int width = 0, height = 0;
  std::vector<int64_t> t_ns;  // One stamp per view.
  std::vector<TargetObservation> views;
};

struct IntrinsicsOptions {
  CameraModelType model = CameraModelType::kMeiRadtan;
  double huber_px = 1.0;              // Robust loss scale.
  int min_corners = kMinPoseCorners;  // Views with fewer corners are not used.
  int max_views = 150;                // Evenly subsampled above this (a 60 s recording has ~1000).
  double drop_view_rms_px = 1.0;      // After the first adjustment, views above this and above
  double drop_view_factor = 3.0;      //   this times the median view rms are dropped.
  int max_iterations = 60;
  // After the first fit, corners farther than this (or 6 x the median corner error, if more) from
  // where the fit puts them are left out and listed (ViewFit::outlier_ids).
  double outlier_corner_px = 1.0;
  int threads = 2;
  // Start from these intrinsics instead of the automatic initialisation (a model of the same
  // type and image size), e.g. a previous calibration.
  std::shared_ptr<const CameraModel> initial;
  Status Validate() const;
};

struct ViewFit {
  int64_t t_ns = 0;
  SE3 T_cam_target;
  double rms_px = 0;
  int corners = 0;
  bool used = false;             // In the final adjustment.
  std::string why_not;           // Why it was not ("too few corners", "rms 3.2 px (median 0.21)", "not sampled").
  std::vector<int> outlier_ids;  // Corners left out as outliers (IntrinsicsOptions::outlier_corner_px).
};

struct IntrinsicsResult {
  std::unique_ptr<CameraModel> model;
  std::vector<ViewFit> views;  // One per input view, same order.
  double rms_px = 0;           // Over the corners of the used views.
  int used_views = 0, dropped_views = 0, corners = 0;
  int outlier_corners = 0;      // Left out over all views.
  double initial_focal_px = 0;  // The MEI focal length the sweep found.
  ErrorStats before, after;     // The final adjustment's corner errors (px, its views) at its start and at its end.
  int iterations = 0;
  std::string BriefReport() const;
};

Result<IntrinsicsResult> CalibrateIntrinsics(const CalibrationTarget& target, const CameraViews& views, const IntrinsicsOptions& options = {});

// The corner error above which a corner is an outlier: max(min_px, 6 x the median of `errors`)
// (pixels; the intrinsics' own outliers and LeaveOutOutlierCorners, detections.h).
double OutlierCornerLimit(std::vector<double> errors, double min_px);

// The target's pose in one view under known intrinsics: from the unprojected corners (a homography
// in a virtual pinhole turned towards them), refined on the reprojection error (Huber, 1 px).
// *rms_px receives the view's reprojection rms. Fails for views that do not span the target.
Result<SE3> EstimateTargetPose(const CalibrationTarget& target, const TargetObservation& view, const CameraModel& model, double* rms_px = nullptr);

// One view's intrinsics and target pose together, from a starting model (e.g. the same camera
// type's calibration): the pose as EstimateTargetPose finds it, then both adjusted (Huber, 1 px).
// Corners more than 3 px off after the first fit are left out and the fit repeated (a corner the
// refinement lost to the background). A single view determines the focal lengths, centre and
// low-order distortion only loosely: this checks a model against a frame, it is not a calibration.
struct SingleViewFit {
  std::unique_ptr<CameraModel> model;
  SE3 T_cam_target;
  double rms_px = 0;        // Over the corners kept.
  int outlier_corners = 0;  // Left out.
};
Result<SingleViewFit> FitSingleView(const CalibrationTarget& target, const TargetObservation& view, const CameraModel& start);

}  // namespace omni::calibration
