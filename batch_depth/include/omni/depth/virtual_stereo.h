#pragma once
// Virtual stereo pairs from a fisheye rig. Each fisheye is split into two virtual views yawed by
// -yaw and +yaw about its Y axis; two adjacent cameras' views that look the same way form a pair.
// A pair is rectified from the rig calibration alone (a common rotation whose x axis is the
// baseline, Fusiello-style), or from a Kalibr calibration of the two virtual views when one is
// given. Each pair owns remap tables from its two fisheye images straight to the rectified images.
//
// Frames: `body` is the rig's IMU frame; `rect` is the left rectified camera (x right along the
// baseline, y down, z forward); the right rectified camera sits at (+baseline, 0, 0) in it.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "omni/core/camera.h"
#include "omni/core/remap.h"
#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"

namespace omni::depth {

enum class RectifiedProjection {
  kPinhole,      // u = f x/z + cx, v = f y/z + cy.
  kCylindrical,  // Cylinder about the baseline: u = f x/r + cx, v = f atan2(y, z) + cy, r = |(y,z)|.
};
const char* ToString(RectifiedProjection p);
Result<RectifiedProjection> RectifiedProjectionFromString(std::string_view s);

struct VirtualStereoOptions {
  int width = 320;  // Rectified image size, px.
  int height = 240;
  double fov_deg = 100;                // Horizontal field of view of each virtual view, degrees.
  double yaw_deg = 45;                 // Virtual views are yawed -yaw and +yaw about the camera's Y axis.
  std::string projection = "pinhole";  // pinhole or cylindrical (rectified images).
  // Pairs as camera indices, two per pair: left0, right0, left1, right1, ... Empty: adjacent
  // cameras 0-1, 1-2, ..., (N-1)-0. Which of the two is left follows from the geometry.
  std::vector<int> pairs;
  // Optional Kalibr calibrations of the virtual pairs (cam0 = the pair's first camera's view,
  // cam1 = the second's; pinhole-radtan, T_cn_cnm1), one per pair in pair order; empty: from the rig.
  std::vector<std::string> calibrations;
  // Camera-to-camera geometry: "chain" (Kalibr's T_cn_cnm1 chain from cam0, where every camera
  // has it; a camera-camera calibration is the better one for stereo) or "imu" (T_cam_imu).
  std::string extrinsics = "chain";

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("width", &width, "rectified image width, px");
    v.Field("height", &height, "rectified image height, px");
    v.Field("fov_deg", &fov_deg, "horizontal field of view of each virtual view, degrees");
    v.Field("yaw_deg", &yaw_deg, "virtual views are yawed -yaw/+yaw about the camera Y axis, degrees");
    v.Field("projection", &projection, "rectified projection: pinhole or cylindrical");
    v.Field("pairs", &pairs, "camera index pairs, flattened [a0, b0, a1, b1, ...]; [] = adjacent cameras");
    v.Field("calibrations", &calibrations, "Kalibr calibrations of the virtual pairs, one per pair; [] = from the rig");
    v.Field("extrinsics", &extrinsics, "camera poses from the T_cn_cnm1 chain (chain) or from T_cam_imu (imu)");
  }
};

struct StereoPair {
  int left_camera = 0;  // Rig camera indices.
  int right_camera = 0;
  double left_yaw_rad = 0;  // The virtual views' yaw about their fisheye's Y axis.
  double right_yaw_rad = 0;
  int width = 0, height = 0;
  RectifiedProjection projection = RectifiedProjection::kPinhole;
  double f = 0, cx = 0, cy = 0;  // Rectified intrinsics, px (same for both images).
  double baseline_m = 0;
  SE3 T_body_rect;                // Left rectified camera in the body frame.
  SE3 T_rightvirt_leftvirt;       // Between the unrectified virtual views (as a Kalibr pair has it).
  bool from_calibration = false;  // Rectified from a Kalibr pair calibration.
  // Remap tables from each fisheye to its rectified image, and masks of rectified pixels that see
  // into their fisheye's image.
  RemapTable left_remap, right_remap;
  cv::Mat left_valid, right_valid;  // CV_8UC1, 255 = valid.

  std::string Name() const;  // "0-1".
  // The unnormalized ray of rectified pixel (u, v) such that the point at disparity d is
  // (f * baseline / d) * ray, in the rect frame. Depth along the ray's scale: z (pinhole) or r.
  Eigen::Vector3d Ray(double u, double v) const;
};

// The cameras' poses in the body frame per options.extrinsics (chain: cam0's T_cam_imu, then the
// T_cn_cnm1 chain; falls back to T_cam_imu when a camera lacks T_cn_cnm1).
Result<std::vector<SE3>> CameraPosesInBody(const Rig& rig, const VirtualStereoOptions& options);

// Builds the pairs of `rig` (whose cameras must be able to see the virtual views).
Result<std::vector<StereoPair>> BuildStereoPairs(const Rig& rig, const VirtualStereoOptions& options);

// Rectifies fisheye images into the pair's left and right images (CV_8UC1; black outside). The
// fisheye images must be CV_8UC1 at their calibration's size (else kInvalidArgument, naming the camera).
Status Rectify(const StereoPair& pair, const cv::Mat& left_fisheye, const cv::Mat& right_fisheye, cv::Mat* left, cv::Mat* right);

}  // namespace omni::depth
