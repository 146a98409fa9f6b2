#include "lucas_kanade.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>

#include <opencv2/imgproc.hpp>

#if defined(__x86_64__) || defined(__SSE2__)
#include <immintrin.h>
#endif

namespace omni::vio::internal {

LkPyramid::LkPyramid(int width, int height) {
  padded_.emplace_back(height + 2 * kBorder, width + 2 * kBorder, CV_8UC1);
  levels_.push_back(padded_[0](cv::Rect(kBorder, kBorder, width, height)));
}

void LkPyramid::Build(int max_level, int min_size) {
  padded_.resize(1);
  levels_.resize(1);
  cv::Size size = levels_[0].size();
  for (int level = 0;; ++level) {
    if (level > 0) {
      padded_.emplace_back(size.height + 2 * kBorder, size.width + 2 * kBorder, CV_8UC1);
      levels_.push_back(padded_.back()(cv::Rect(kBorder, kBorder, size.width, size.height)));
      cv::pyrDown(levels_[level - 1], levels_[level], size);
    }
    // The level is a view into its padded buffer: only the border is written.
    cv::copyMakeBorder(levels_[level], padded_[level], kBorder, kBorder, kBorder, kBorder, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
    size = cv::Size((size.width + 1) / 2, (size.height + 1) / 2);
    if (level >= max_level || size.width <= min_size || size.height <= min_size) break;
  }
}

LkPyramid LkPyramid::FromImage(const cv::Mat& gray, int max_level, int min_size) {
  LkPyramid p(gray.cols, gray.rows);
  gray.copyTo(p.base());
  p.Build(max_level, min_size);
  return p;
}

namespace {

namespace portable {
#include "lucas_kanade_kernel.inc"
}  // namespace portable

#if defined(__x86_64__)
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
#define OMNI_LK_AVX2 1
#include "lucas_kanade_kernel.inc"
#undef OMNI_LK_AVX2
}  // namespace avx2
#pragma GCC pop_options
#endif

void CheckOptions(const LkOptions& o) {
  // Internal callers only: the front end validates its options; a wrong window here is a bug.
  CV_Assert(o.window >= 3 && o.window <= LkPyramid::kMaxWindow);
}

}  // namespace

void TrackLkPortable(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
                     std::vector<uint8_t>* status, const LkOptions& o) {
  CheckOptions(o);
  portable::TrackAll(prev, next, prev_pts, next_pts, status, o);
}

void TrackLk(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
             std::vector<uint8_t>* status, const LkOptions& o) {
  CheckOptions(o);
#if defined(__x86_64__)
  static const bool has_avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (has_avx2) return avx2::TrackAll(prev, next, prev_pts, next_pts, status, o);
#endif
  portable::TrackAll(prev, next, prev_pts, next_pts, status, o);
}

}  // namespace omni::vio::internal
