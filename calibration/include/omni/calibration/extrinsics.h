#pragma once
// Camera-camera extrinsics of a rig from a recording of a static target: wherever two cameras see
// the target in one frame set, their relative pose follows from the two target poses; these
// links form a graph over the cameras (every camera must be connected to camera 0), a spanning
// tree of the best-supported links starts the rig, and one joint bundle adjustment refines the
// intrinsics of every camera, the cameras' poses in camera 0's frame and the target's pose in
// every frame set used.

#include <memory>
#include <string>
#include <vector>

#include "omni/calibration/detections.h"
#include "omni/calibration/error_stats.h"
#include "omni/calibration/target.h"
#include "omni/core/camera.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"

namespace omni::calibration {

struct ExtrinsicsOptions {
  int max_frame_sets = 400;      // Frame sets in the joint adjustment (those seen by two cameras first).
  int min_shared_views = 3;      // Frame sets two cameras must share to link them.
  double max_view_rms_px = 2.0;  // A camera's view with a worse target pose is not used.
  double huber_px = 1.0;
  bool refine_intrinsics = true;  // Adjust the intrinsics jointly (else hold them).
  // After the solve, corners farther off than this (or 6 x the median corner error, if more) are
  // left out and the adjustment solved again (OutlierCornerLimit, intrinsics.h).
  double outlier_corner_px = 1.0;
  int max_iterations = 50;
  int threads = 2;
  Status Validate() const;
};

struct CameraLink {
  int a = 0, b = 0;  // Rig camera indices.
  int shared_views = 0;
  double rotation_spread_deg = 0;  // Median deviation of the per-view relative poses from their consensus.
  double translation_spread_m = 0;
};

struct ExtrinsicsResult {
  std::vector<int> cameras;                          // Rig indices, as in the detections.
  std::vector<std::unique_ptr<CameraModel>> models;  // Per entry (refined when asked).
  std::vector<SE3> T_cam_cam0;                       // Per entry: this camera from the first.
  std::vector<double> camera_rms_px;                 // Per entry, in the joint adjustment.
  std::vector<int> camera_corners;
  std::vector<CameraLink> links;  // Every pair that shares views.
  int frame_sets_used = 0;
  double rms_px = 0;
  ErrorStats before, after;  // The corners' reprojection errors (px) at the start and at the end of the adjustment.
  int outlier_corners = 0;   // Left out after the first solve.
  std::string BriefReport() const;
};

// `models` holds one calibrated model per entry of detections.cameras.
Result<ExtrinsicsResult> CalibrateExtrinsics(const CalibrationTarget& target, const RecordingDetections& detections,
                                             const std::vector<const CameraModel*>& models, const ExtrinsicsOptions& options = {});

}  // namespace omni::calibration
