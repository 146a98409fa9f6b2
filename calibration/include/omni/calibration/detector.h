#pragma once
// AprilGrid detection on one grey image: candidate quadrilaterals from a thresholded image whose
// black regions are shrunk (so that each tag's border comes loose from the gap squares it touches
// at its corners), every candidate's corners refined to sub-pixel on the original image (they are
// X-junctions with the gap squares), its 10 x 10 cells read and decoded against the 36h11 family
// (OpenCV's aruco dictionary), then the grid completed: a tag that no candidate found is looked for
// where its detected neighbours put it (a local homography over the target plane) and kept only if
// it decodes to the expected id there. Each tag's quad must be convex, turn the way the printed
// target does (no mirror) and agree with its neighbours' homography.
//
// Corner pixels follow the camera model convention (pixel centres at integers).

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "omni/calibration/target.h"
#include "omni/core/camera.h"
#include "omni/core/status.h"

namespace omni::calibration {

struct DetectorOptions {
  // Candidate passes on the image, black shrunk by 1..max_shrink_px pixels: a tag's border touches
  // the gap squares at its corners, shrinking separates them.
  int max_shrink_px = 1;
  // Then candidate passes on the image downsampled by 2 (black shrunk by 1..half_resolution_passes
  // pixels there, 2..2n full-resolution pixels): the large, close tags whose corners join their
  // neighbours' over more than a pixel, at a quarter of a full-resolution pass's cost. Corners
  // are refined and tags decoded at full resolution. (Only downsampled passes lose small tags:
  // 4% of the visible ones on rendered 1280x800 views; full-resolution passes shrunk by 2 and 3
  // found what this finds, at three times the cost.)
  int half_resolution_passes = 1;
  double min_contrast = 15;          // Grey levels between the tag's black and white cells.
  double max_correction_rate = 0.6;  // Of the family's correctable bits (OpenCV's convention).
  double max_border_errors = 0.1;    // Fraction of border cells allowed to read white.
  bool complete_grid = true;         // Look for missing tags next to detected ones.
  int min_tags = 1;                  // Fewer decoded tags: no detection.
  double max_neighbour_error = 0.3;  // Of the tag's side: corners vs. the neighbours' homography.
  Status Validate() const;
};

// A view needs this many corners for a target pose the later stages use (intrinsics, extrinsics,
// camera-IMU, the report).
inline constexpr int kMinPoseCorners = 12;

// The target corners seen in one image.
struct TargetObservation {
  std::vector<int> ids;                  // Point ids (CalibrationTarget numbering), ascending.
  std::vector<Eigen::Vector2d> corners;  // Pixels, same order.
  int tags = 0;                          // Tags decoded.
  int tags_from_completion = 0;          // Of those, found by grid completion.
  bool empty() const { return ids.empty(); }
  // The observation with only the corners (by index) that `keep` accepts.
  template <typename Keep>
  TargetObservation Filtered(Keep keep) const {
    TargetObservation out = *this;
    out.ids.clear();
    out.corners.clear();
    for (size_t i = 0; i < ids.size(); ++i) {
      if (!keep(i)) continue;
      out.ids.push_back(ids[i]);
      out.corners.push_back(corners[i]);
    }
    return out;
  }
};

// Detects the target in a mono8 image. An image without the target gives an empty observation
// (not an error); errors are for bad arguments (image type, options, a target type the detector
// does not handle).
Result<TargetObservation> DetectTarget(const CalibrationTarget& target, const cv::Mat& gray, const DetectorOptions& options = {});

// Refines detected AprilGrid corners again in undistorted views (TartanCalib's idea): once a
// model of the camera exists, each corner's neighbourhood is resampled into a small virtual pinhole
// image looking along the corner's ray, at the fisheye's own scale there, where the X-junction is
// straight again; the sub-pixel refinement runs there and the result maps back through the model.
// Towards a fisheye's edge this removes the bias of refining on the distorted image (up to ~1 px).
// There, with `fit_junction`, a blurred ideal X-junction (two straight edges, one contrast) is
// fitted to the corner's clean neighbourhood (1.7 cells around it) after the gradient refinement:
// on noisy small-cell views the gradient's window must stay within 0.8 cells and its noise shows.
// A corner whose refinement there moves it more than `max_move_px` is left out (the first pass
// lost that junction: seen 4 px off at the image's border); one the view cannot be made for (it
// would leave the model's domain) keeps its first position. Tags may then have fewer than four.
TargetObservation RefineCornersUndistorted(const CalibrationTarget& target, const cv::Mat& gray, const TargetObservation& obs, const CameraModel& model,
                                           double max_move_px = 1.5, bool fit_junction = true);

// TartanCalib's re-detection: once a model of the camera exists, the target's pose from the
// detected corners (at least 3 tags, reprojecting within 1 px rms) predicts every tag that was not
// found, wherever the model puts all four of its corners in the image with cells of at least 1.5
// px; each one is refined in undistorted views (RefineCornersUndistorted, with the junction fit),
// kept where no corner moved half a cell from the prediction and its bits read as the expected tag
// (<= 4 of 36 differ), and added. Towards a fisheye's edge, where tags are squeezed and curved too
// much for the candidate search and the grid completion's local homography, this brings in the
// observations that the outer field of view needs. *added receives the number of tags added.
TargetObservation DetectTagsThroughModel(const CalibrationTarget& target, const cv::Mat& gray, const TargetObservation& obs, const CameraModel& model,
                                         const DetectorOptions& options = {}, int* added = nullptr);

}  // namespace omni::calibration
