#pragma once
// Omni-Depth kernel: frame sets in, per-pair disparity and depth and a body-frame point cloud out.
// No I/O inside; the batch driver and the live mode feed it the same way.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "omni/core/rig.h"
#include "omni/core/status.h"
#include "omni/depth/disparity.h"
#include "omni/depth/virtual_stereo.h"
#include "omni/formats/log.h"

namespace omni::depth {

struct DepthOptions {
  VirtualStereoOptions stereo;
  std::string backend = "sgbm";  // sgbm or onnx.
  SgbmOptions sgbm;
  OnnxOptions onnx;
  double min_depth_m = 0.2;  // Depth range kept (along the rectified ray's depth), m.
  double max_depth_m = 10.0;
  int pixel_step = 1;  // Cloud from every n-th pixel in u and v.
  int threads = 0;     // Pairs computed in parallel (0: one per core, at most one per pair).

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Section("stereo", "virtual stereo pairs", [&](auto& s) { stereo.VisitFields(s); });
    v.Field("backend", &backend, "disparity backend: sgbm or onnx");
    v.Section("sgbm", "OpenCV semi-global block matching", [&](auto& s) { sgbm.VisitFields(s); });
    v.Section("onnx", "ONNX stereo network through OpenCV DNN", [&](auto& s) { onnx.VisitFields(s); });
    v.Field("min_depth_m", &min_depth_m, "nearest depth kept, m");
    v.Field("max_depth_m", &max_depth_m, "farthest depth kept, m");
    v.Field("pixel_step", &pixel_step, "cloud from every n-th pixel in u and v");
    v.Field("threads", &threads, "pairs computed in parallel (0: one per core)");
  }
};

struct PairResult {
  int pair = 0;
  bool computed = false;      // False when an image of the pair was missing.
  cv::Mat left, right;        // Rectified images, CV_8UC1.
  cv::Mat disparity;          // CV_32FC1, px, NaN = none.
  cv::Mat depth;              // CV_32FC1, m along the rectified ray's depth (z, or r), NaN = none.
  double valid_fraction = 0;  // Share of the pair's visible pixels with a depth in range.
  std::vector<Eigen::Vector3f> points_body;
  double remap_ms = 0, disparity_ms = 0, cloud_ms = 0;
};

struct DepthFrame {
  int64_t t_ns = 0;
  std::vector<PairResult> pairs;
  // All pairs' points in the body frame and, per point, its pair index.
  std::vector<Eigen::Vector3f> points_body;
  std::vector<float> pair_of_point;
  double wall_ms = 0;
};

class WorkerPool;  // depth_estimator.cc: the pairs' threads, started once.

class DepthEstimator {
 public:
  static Result<std::unique_ptr<DepthEstimator>> Create(const Rig& rig, const DepthOptions& options);
  ~DepthEstimator();
  // Images must be mono8 (bgr8/rgb8 are converted) at the rig's resolution.
  Result<DepthFrame> Process(const formats::FrameSet& frame_set);

  const std::vector<StereoPair>& pairs() const { return pairs_; }
  const DepthOptions& options() const { return options_; }

 private:
  DepthEstimator() = default;
  Status ComputePair(size_t k, const cv::Mat& left, const cv::Mat& right, PairResult* out);

  Rig rig_;
  DepthOptions options_;
  std::vector<StereoPair> pairs_;
  std::vector<std::unique_ptr<DisparityBackend>> backends_;  // One per pair.
  std::unique_ptr<WorkerPool> pool_;
};

}  // namespace omni::depth
