#pragma once
// Calibration targets as Kalibr defines them, so that the same printed targets work:
//
// AprilGrid (Kalibr `target_type: aprilgrid`, or Basalt's aprilgrid JSON): tagRows x tagCols
// AprilTags of family 36h11, ids 0.. row by row from the bottom-left tag (target frame: x to the
// right and y up as seen from the front, z out of the printed face). Each tag is tagSize metres edge to
// edge of its black border (2 bits wide: 6 x 6 data bits + 2 border bits each side = 10 cells);
// neighbouring tags are tagSpacing * tagSize apart, with a black square of that side in every gap
// crossing (the X-junctions that the corner refinement locks onto).
//
// Corner numbering (Kalibr's): the grid of 2 tagRows x 2 tagCols tag corners, point id =
// row * 2 tagCols + col, row 0 along the bottom edge. Tag t (row r = t / tagCols, col c =
// t % tagCols) owns points (2r, 2c) bottom-left, (2r, 2c+1) bottom-right, (2r+1, 2c+1) top-right,
// (2r+1, 2c) top-left.
//
// Checkerboard (Kalibr `target_type: checkerboard`): targetRows x targetCols inner corners,
// rowSpacingMeters / colSpacingMeters apart, point id = row * targetCols + col.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni::calibration {

// Kalibr's corner k of a tag (bottom-left, bottom-right, top-right, top-left of the printed tag) is
// corner kMarkerCorner[k] (top-left, top-right, bottom-right, bottom-left) of OpenCV's 36h11 marker
// image: on Kalibr's grids that image is printed upside down (the marker's top row along the tag's
// bottom edge). Found on a real Kalibr grid (the reference platform's frame, detector_test).
inline constexpr int kMarkerCorner[4] = {1, 0, 3, 2};

enum class TargetType { kAprilGrid, kCheckerboard };
const char* ToString(TargetType type);

struct CalibrationTarget {
  TargetType type = TargetType::kAprilGrid;
  // AprilGrid.
  int tag_rows = 6, tag_cols = 6;
  double tag_size_m = 0.088;  // Edge to edge of the black border.
  double tag_spacing = 0.3;   // Gap between tags as a fraction of tag_size_m.
  int tag_border_bits = 2;    // Kalibr's grids: 2.
  // Checkerboard (inner corners).
  int rows = 0, cols = 0;
  double row_spacing_m = 0, col_spacing_m = 0;

  // A 6x6 AprilGrid of 88 mm tags (Kalibr's example target).
  static CalibrationTarget KalibrAprilGrid6x6();
  // Loads a Kalibr target YAML or a Basalt aprilgrid JSON (chosen by content). Unknown keys,
  // missing keys and values out of range are errors naming the file and the key.
  static Result<CalibrationTarget> Load(const std::string& path);
  Status Validate() const;
  // Writes Kalibr's target YAML.
  Status SaveKalibr(const std::string& path) const;

  int NumPoints() const;
  // Point id -> target frame (metres, z = 0).
  Eigen::Vector3d Point(int id) const;
  // Number of tags (0 for a checkerboard).
  int NumTags() const { return type == TargetType::kAprilGrid ? tag_rows * tag_cols : 0; }
  // The point ids of tag `tag_id`'s corners in the order bottom-left, bottom-right, top-right,
  // top-left (target frame).
  std::array<int, 4> TagCorners(int tag_id) const;
  // Width and height of the printed area (metres), from the outer edges of the outer tags (AprilGrid)
  // or one square beyond the outer corners (checkerboard).
  Eigen::Vector2d Extent() const;
  // The centre of the printed area in the target frame.
  Eigen::Vector3d Center() const;
  // "aprilgrid 6x6, tags 88.0 mm, spacing 0.30 (144 corners)".
  std::string Summary() const;
};

// An axis-aligned black rectangle in the target frame (x right, y up, metres).
struct TargetRect {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

// The target's ink in its own frame, the one description that the simulator's picture
// (RenderTargetImage) and the printed file (target_print.h) are both drawn from: the tags (an
// AprilGrid's: each tag_size_m square at `origin`, its bottom-left, holding cells x cells marker
// cells, row 0 at the tag's top, 0 black: 36h11 with Kalibr's border, upside down as Kalibr prints
// it, kMarkerCorner) and the solid squares (a checkerboard's; an AprilGrid's in the gaps at every
// tag corner, the outer ones included).
struct TargetLayout {
  struct Tag {
    Eigen::Vector2d origin = Eigen::Vector2d::Zero();
    int cells = 0;
    std::vector<uint8_t> bits;  // cells x cells, row-major.
  };
  std::vector<Tag> tags;
  std::vector<TargetRect> squares;
};
Result<TargetLayout> LayOutTarget(const CalibrationTarget& target);

// The target as a printable image: white background, black where ink goes, row 0 at the top of
// the printed area (target +y), `pixels_per_cell` pixels per tag bit (AprilGrid) or per square /
// 10 (checkerboard). The image spans Extent() plus `margin_cells` of white on every side; *origin_px
// receives the pixel position (x, y; pixel centres at integers, y down) of the target frame's
// origin and *metres_per_pixel the scale.
struct TargetImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;  // Row-major, 0 black, 255 white.
  double metres_per_pixel = 0;
  Eigen::Vector2d origin_px = Eigen::Vector2d::Zero();
};
Result<TargetImage> RenderTargetImage(const CalibrationTarget& target, int pixels_per_cell, int margin_cells = 2);

}  // namespace omni::calibration
