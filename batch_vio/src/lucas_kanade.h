#pragma once
// Pyramidal Lucas-Kanade tracking of sparse points (internal): the front end's temporal tracks,
// their backward checks, the keyframes' re-alignment and the cross-camera matches.
//
// The algorithm and its stopping rules are OpenCV's calcOpticalFlowPyrLK (Bouguet's pyramidal
// formulation): per level, coarsest first, the template's gradient matrix G = sum g g^T over the
// window is built once at the point in the first image, and each iteration samples the second
// image bilinearly, b = sum (J - I) g, and steps by -G^-1 b; it stops after max_iterations, when
// the step is below epsilon, or when a step undoes the one before (then half of it is taken
// back). A point fails (status 0) where its window leaves the image or G's smaller eigenvalue,
// divided by the window's area, is below OpenCV's default threshold (1e-4 in OpenCV's units: a
// Scharr gradient of 32 per grey level per pixel, sums scaled by 2^-20) at the finest level.
//
// What differs, for speed: the gradient is taken on the template (a Scharr kernel on the
// (win+2)^2 bilinearly sampled patch, which is OpenCV's Scharr image sampled bilinearly at the
// same point: both are linear filters and commute; a window reaching past the image takes the
// per-pixel gradients there as zero, as OpenCV's zero-padded derivative images do), so a pyramid
// holds images only, not their derivative images (OpenCV builds those for every level of every
// image); sums are in float over
// the window as one flat array eight lanes at a time (OpenCV: 16-bit fixed point, four lanes and a
// scalar tail per 11 px row), compiled for AVX2/FMA where the CPU has it.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace omni::vio::internal {

// An image pyramid whose levels are views into buffers with kBorder px of reflected border on
// every side (OpenCV's BORDER_REFLECT_101, as cv::buildOpticalFlowPyramid pads), so a window near
// the edge reads defined pixels.
class LkPyramid {
 public:
  static constexpr int kBorder = 32;
  static constexpr int kMaxWindow = 23;  // The border covers a window this wide plus the template's 1 px ring and a vector's over-read.

  // Level 0 of a width x height image, to be written (e.g. by a remap) before Build.
  LkPyramid(int width, int height);
  cv::Mat& base() { return levels_[0]; }
  // Pads level 0 and builds levels 1..max_level by cv::pyrDown (each (w+1)/2 x (h+1)/2), stopping
  // early at a level narrower or lower than min_size px.
  void Build(int max_level, int min_size);
  // From an existing image (copied).
  static LkPyramid FromImage(const cv::Mat& gray, int max_level, int min_size);

  int levels() const { return static_cast<int>(levels_.size()); }
  const cv::Mat& level(int i) const { return levels_[i]; }

 private:
  std::vector<cv::Mat> padded_, levels_;
};

struct LkOptions {
  int window = 11;    // 3..LkPyramid::kMaxWindow px (the window spans (window - 1) / 2 px before the point).
  int max_level = 3;  // Coarsest level used (0: the image only); at most the pyramids' levels - 1.
  int max_iterations = 30;
  double epsilon = 0.01;     // Stop when a step is shorter than this, px.
  bool use_initial = false;  // next_pts holds the starting guesses (else the search starts at prev_pts).
};

// Tracks prev_pts from `prev` into `next`: next_pts (resized; read as guesses with use_initial) and
// status (1: tracked) per point.
void TrackLk(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
             std::vector<uint8_t>* status, const LkOptions& o);

// The same on the portable code path only (no AVX2 dispatch): for tests that compare the two.
void TrackLkPortable(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
                     std::vector<uint8_t>* status, const LkOptions& o);

// Affine re-alignment of a feature to its first appearance (the keyframes' drift correction):
// the template is `ref`'s level 0 around ref_pt; it finds the warp x -> pt + A x (x relative to
// ref_pt, in px) under which `cur`'s level 0 matches it, up to a gain and an offset of brightness
// (the current patch is normalised to the template's mean and deviation each iteration), by
// inverse-compositional Gauss-Newton on the six affine parameters (Baker & Matthews 2004). A
// translation-only alignment is biased once the patch has changed its scale or shape (0.18 px of
// median error after 8 frames, 0.56 px after 40 on a simulated flight; affine: 0.11 and 0.16 px). *pt and *A hold the starting warp (the track's position and
// its last A) and get the result; false where the template has too little texture, the window leaves the images, the warp degenerates (A's singular values
// outside [0.5, 2]) or it does not converge.
struct AffineOptions {
  int window = 15;  // 5..LkPyramid::kMaxWindow px, odd.
  // An alignment that has not settled within 8 steps is one along an edge or into a changed view,
  // and lands off (20 before: on the scene-geometry test the 40-frame tracks' p90 error 0.46 ->
  // 0.37 px, 275 -> 233 of them; four cameras' ATE on 24 30 s flights 13% lower on every rig).
  int max_iterations = 8;
  double epsilon = 0.01;  // Stop when the window's centre moves less than this, px.
};
bool AlignAffine(const LkPyramid& ref, cv::Point2f ref_pt, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A, const AffineOptions& o);

class AffineTemplate;
namespace detail {
bool AlignAffineImpl(const AffineTemplate& tmpl, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A, const AffineOptions& o, bool simd);
}  // namespace detail

// The template's part of the alignment (the patch, its steepest-descent images and the inverse
// Gauss-Newton matrix), built once and kept with a track: its reference never changes.
class AffineTemplate {
 public:
  // From `ref`'s level 0 around ref_pt; false (and not ok()) where the window leaves the image or
  // the patch has too little texture.
  bool Build(const LkPyramid& ref, cv::Point2f ref_pt, int window);
  bool ok() const { return !data_.empty() && t_dev_ > 0; }

 private:
  friend bool detail::AlignAffineImpl(const AffineTemplate&, const LkPyramid&, cv::Point2f*, cv::Matx22f*, const AffineOptions&, bool);
  const float* sd(int k) const { return data_.data() + static_cast<size_t>(k + 1) * npp_; }
  float* sd(int k) { return data_.data() + static_cast<size_t>(k + 1) * npp_; }
  int h_ = 0, n_ = 0, np_ = 0, npp_ = 0;
  std::vector<float> data_;  // The zero-mean template, then its six steepest-descent images, npp_ each.
  cv::Matx<double, 6, 6> H_inv_;
  double t_dev_ = 0;
};
// The same from a template built before (its window is the template's; o.window is not used).
bool AlignAffine(const AffineTemplate& tmpl, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A, const AffineOptions& o);
// The same on the portable code path only (no AVX2 gathers): for tests that compare the two.
bool AlignAffinePortable(const AffineTemplate& tmpl, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A, const AffineOptions& o);

}  // namespace omni::vio::internal
