#pragma once
// Bilinear remapping of 8-bit single-channel images through a precomputed table: a fisheye image
// resampled into a virtual camera (the VIO front end's cylinders, depth's rectified views).
//
// The result is that of cv::remap(INTER_LINEAR, BORDER_CONSTANT, 0) on the same source positions,
// with the positions quantised to 1/128 px (cv::remap's fixed-point tables: 1/32 px). It is
// several times faster on such tables (cv::remap tests the border per pixel where a block holds
// any position off the image; here the few output pixels whose 2x2 source footprint is not wholly
// inside the image take a separate, checked pass, and those without a source are set to 0).
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "omni/core/status.h"

namespace omni {

class RemapTable {
 public:
  static constexpr int kFractionBits = 7;  // Source positions in 1/128 px.

  RemapTable() = default;
  // map_x, map_y: out_height rows of out_width source positions (pixel centres at integers, row-
  // major) in a src_width x src_height image. A position that is not finite, or whose footprint
  // has no tap inside the image (the convention of a -1 for "no source"), gives 0; taps off the
  // image count as 0 (BORDER_CONSTANT). Both sizes must be at least 2x2 and below 32768.
  static Result<RemapTable> Create(int src_width, int src_height, int out_width, int out_height, const float* map_x, const float* map_y);

  // src: src_height() rows of src_width() bytes, the rows src_step bytes apart; dst: out_height()
  // rows of out_width() bytes, dst_step apart. The two must not overlap.
  void Apply(const uint8_t* src, size_t src_step, uint8_t* dst, size_t dst_step) const;

  // The quantised source position output pixel (u, v) samples; NaN where it has none.
  Eigen::Vector2f Source(int u, int v) const;

  int src_width() const { return src_width_; }
  int src_height() const { return src_height_; }
  int out_width() const { return out_width_; }
  int out_height() const { return out_height_; }

 private:
  struct Tap {
    int16_t x = 0, y = 0;    // The footprint's top-left source pixel.
    uint8_t fx = 0, fy = 0;  // Weights of the right column / bottom row, in 1/128.
  };
  int src_width_ = 0, src_height_ = 0, out_width_ = 0, out_height_ = 0;
  // Per output pixel, in arrays of their own (eight pixels' weights load as one vector); the
  // checked and empty pixels read a safe (0, 0) with weight 0 here and are written afterwards.
  std::vector<int16_t> x_, y_;
  std::vector<uint8_t> fx_, fy_;
  std::vector<std::pair<uint32_t, Tap>> edge_;  // Output pixels (ascending) whose footprint leaves the image.
  std::vector<uint32_t> empty_;                 // Output pixels without a source (set to 0), ascending.
};

}  // namespace omni
