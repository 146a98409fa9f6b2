#pragma once
// Disparity backends behind one interface: OpenCV's semi-global block matching (the CPU default)
// and an ONNX stereo network run through OpenCV DNN (HITNet-style exports: input [1,2,H,W] grey
// left/right in 0..1, output [1,H,W,1] disparity in pixels of the network's input width).
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "omni/core/status.h"

namespace omni::depth {

struct SgbmOptions {
  int min_disparity = 0;         // px.
  int num_disparities = 64;      // px, a multiple of 16 (64 at f = 134 px, b = 0.14 m: depth >= 0.3 m).
  int block_size = 9;            // Matching window side, odd, px (9: lowest far-range noise on the sim, 2 ms faster than 5).
  int p1 = 0;                    // Smoothness penalties; 0: 8 and 32 x block_size^2.
  int p2 = 0;
  int uniqueness_ratio = 10;     // Best match must beat the second best by this margin, %.
  int speckle_window = 100;      // Connected regions smaller than this are removed, px (0: off).
  int speckle_range = 2;         // Disparity variation inside one region, px.
  int disp12_max_diff = 1;       // Left-right consistency check tolerance, px (< 0: off).
  int pre_filter_cap = 31;       // Truncation of the prefiltered image derivative.
  std::string mode = "sgbm_3way";  // sgbm (5 directions), hh (8 directions, full), sgbm_3way, hh4.

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("min_disparity", &min_disparity, "smallest disparity searched, px");
    v.Field("num_disparities", &num_disparities, "disparity search range, px (multiple of 16)");
    v.Field("block_size", &block_size, "matching window side, px (odd)");
    v.Field("p1", &p1, "small-change smoothness penalty (0: 8 * block_size^2)");
    v.Field("p2", &p2, "large-change smoothness penalty (0: 32 * block_size^2)");
    v.Field("uniqueness_ratio", &uniqueness_ratio, "best cost must beat the second best by this margin, %");
    v.Field("speckle_window", &speckle_window, "remove disparity blobs smaller than this, px (0: off)");
    v.Field("speckle_range", &speckle_range, "disparity variation allowed inside a blob, px");
    v.Field("disp12_max_diff", &disp12_max_diff, "left-right consistency tolerance, px (< 0: off)");
    v.Field("pre_filter_cap", &pre_filter_cap, "prefilter truncation");
    v.Field("mode", &mode, "sgbm, hh, sgbm_3way or hh4");
  }
};

struct OnnxOptions {
  std::string model;            // .onnx file.
  std::string target = "cpu";   // cpu or cuda (needs an OpenCV built with CUDA DNN).
  int input_width = 0;          // The network's input size; 0: the rectified image size.
  int input_height = 0;
  int speckle_window = 100;     // Speckle filter on the network's output (0: off).
  double speckle_range = 2.0;   // px.

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("model", &model, "ONNX stereo model (input [1,2,H,W] grey 0..1, output [1,H,W,1] disparity)");
    v.Field("target", &target, "cpu or cuda");
    v.Field("input_width", &input_width, "network input width, px (0: the rectified width)");
    v.Field("input_height", &input_height, "network input height, px (0: the rectified height)");
    v.Field("speckle_window", &speckle_window, "remove disparity blobs smaller than this, px (0: off)");
    v.Field("speckle_range", &speckle_range, "disparity variation allowed inside a blob, px");
  }
};

class DisparityBackend {
 public:
  virtual ~DisparityBackend() = default;
  virtual std::string name() const = 0;
  // left, right: rectified CV_8UC1 images of one size. Returns CV_32FC1 disparity of the left image
  // in pixels (sub-pixel), NaN where there is none. Not thread-safe: one backend per pair.
  virtual Result<cv::Mat> Compute(const cv::Mat& left, const cv::Mat& right) = 0;
};

Result<std::unique_ptr<DisparityBackend>> CreateSgbmBackend(const SgbmOptions& options);
Result<std::unique_ptr<DisparityBackend>> CreateOnnxBackend(const OnnxOptions& options);

}  // namespace omni::depth
