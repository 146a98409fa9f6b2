#include "omni/depth/depth_estimator.h"

#include "omni/formats/grey_image.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include <opencv2/imgproc.hpp>

namespace omni::depth {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(); }

}  // namespace

// Threads started once and given each frame set's pairs, instead of threads started and joined for
// every frame set. Run(n, fn) calls fn(0..n-1) on the workers, each index once, and returns when all
// are done. The caller only waits: taking pairs on the calling thread too made a frame set 1.6x
// slower in depth_bench (26-28 -> 41-53 ms; the SGBM's own TBB parallelism then competes with the
// caller's), dedicated workers 21 ms against 21-23 ms for threads per frame set.
class WorkerPool {
 public:
  explicit WorkerPool(int threads) {
    for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { Work(); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> l(mu_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }
  void Run(size_t n, const std::function<void(size_t)>& fn) {
    {
      std::lock_guard<std::mutex> l(mu_);
      fn_ = &fn;
      n_ = n;
      next_ = 0;
      running_ = workers_.size();
      ++generation_;
    }
    wake_.notify_all();
    std::unique_lock<std::mutex> l(mu_);
    done_.wait(l, [&] { return running_ == 0; });
    fn_ = nullptr;
  }

 private:
  void Work() {
    uint64_t seen = 0;
    for (;;) {
      const std::function<void(size_t)>* fn;
      size_t n;
      {
        std::unique_lock<std::mutex> l(mu_);
        wake_.wait(l, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
        fn = fn_;
        n = n_;
      }
      for (;;) {  // Indices until none is left.
        size_t k;
        {
          std::lock_guard<std::mutex> l(mu_);
          if (next_ >= n) break;
          k = next_++;
        }
        (*fn)(k);
      }
      {
        std::lock_guard<std::mutex> l(mu_);
        --running_;
      }
      done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable wake_, done_;
  const std::function<void(size_t)>* fn_ = nullptr;
  size_t n_ = 0, next_ = 0, running_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
};

DepthEstimator::~DepthEstimator() = default;

Status DepthOptions::Validate() const {
  OMNI_RETURN_IF_ERROR(stereo.Validate());
  if (backend != "sgbm" && backend != "onnx") return InvalidArgumentError("backend must be sgbm or onnx, got '" + backend + "'");
  OMNI_RETURN_IF_ERROR(sgbm.Validate());
  OMNI_RETURN_IF_ERROR(onnx.Validate());
  if (!(min_depth_m > 0 && max_depth_m > min_depth_m)) return InvalidArgumentError("need 0 < min_depth_m < max_depth_m");
  if (pixel_step < 1) return InvalidArgumentError("pixel_step must be >= 1");
  if (threads < 0) return InvalidArgumentError("threads must be >= 0");
  return Status::Ok();
}

Result<std::unique_ptr<DepthEstimator>> DepthEstimator::Create(const Rig& rig, const DepthOptions& options) {
  OMNI_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<DepthEstimator> e(new DepthEstimator);
  e->rig_ = rig;
  e->options_ = options;
  OMNI_ASSIGN_OR_RETURN(e->pairs_, BuildStereoPairs(rig, options.stereo));
  for (size_t k = 0; k < e->pairs_.size(); ++k) {
    Result<std::unique_ptr<DisparityBackend>> b = options.backend == "sgbm" ? CreateSgbmBackend(options.sgbm) : CreateOnnxBackend(options.onnx);
    if (!b.ok()) return b.status();
    e->backends_.push_back(std::move(*b));
  }
  return e;
}

Status DepthEstimator::ComputePair(size_t k, const cv::Mat& left_fisheye, const cv::Mat& right_fisheye, PairResult* out) {
  const StereoPair& p = pairs_[k];
  auto t0 = std::chrono::steady_clock::now();
  OMNI_RETURN_IF_ERROR(Rectify(p, left_fisheye, right_fisheye, &out->left, &out->right));
  out->remap_ms = MsSince(t0);
  t0 = std::chrono::steady_clock::now();
  OMNI_ASSIGN_OR_RETURN(out->disparity, backends_[k]->Compute(out->left, out->right));
  out->disparity_ms = MsSince(t0);
  t0 = std::chrono::steady_clock::now();
  const double fb = p.f * p.baseline_m;
  out->depth = cv::Mat(p.height, p.width, CV_32FC1, cv::Scalar(NAN));
  const Eigen::Matrix3f R = p.T_body_rect.rotation().cast<float>();
  const Eigen::Vector3f t = p.T_body_rect.translation().cast<float>();
  size_t visible = 0, valid = 0;
  const int step = options_.pixel_step;
  for (int v = 0; v < p.height; ++v) {
    const uint8_t* lv = p.left_valid.ptr<uint8_t>(v);
    const float* d = out->disparity.ptr<float>(v);
    float* z = out->depth.ptr<float>(v);
    for (int u = 0; u < p.width; ++u) {
      if (!lv[u]) continue;
      ++visible;
      const float disp = d[u];
      if (!(disp > 0)) continue;
      // The match must land where the right camera sees its fisheye image.
      const int ur = static_cast<int>(std::lround(u - disp));
      if (ur < 0 || !p.right_valid.at<uint8_t>(v, ur)) continue;
      const double depth = fb / disp;
      if (depth < options_.min_depth_m || depth > options_.max_depth_m) continue;
      z[u] = static_cast<float>(depth);
      ++valid;
      if (u % step == 0 && v % step == 0) out->points_body.push_back(R * (p.Ray(u, v) * depth).cast<float>() + t);
    }
  }
  out->valid_fraction = visible ? static_cast<double>(valid) / visible : 0.0;
  out->cloud_ms = MsSince(t0);
  out->computed = true;
  return Status::Ok();
}

Result<DepthFrame> DepthEstimator::Process(const formats::FrameSet& fs) {
  const auto t_start = std::chrono::steady_clock::now();
  if (static_cast<int>(fs.images.size()) != rig_.num_cameras()) {
    return InvalidArgumentError("frame set at " + std::to_string(fs.t_ns) + " ns has " + std::to_string(fs.images.size()) + " image slots, the rig has " +
                                std::to_string(rig_.num_cameras()) + " cameras");
  }
  std::vector<std::optional<cv::Mat>> grey(fs.images.size());
  for (size_t c = 0; c < fs.images.size(); ++c) {
    if (!fs.images[c]) continue;
    Result<cv::Mat> g = formats::GreyImage(*fs.images[c]);
    if (!g.ok()) return g.status().WithContext("camera " + std::to_string(c) + " at " + std::to_string(fs.t_ns) + " ns");
    const CameraModel& m = *rig_.cameras[c].model;
    if (g->cols != m.width() || g->rows != m.height()) {
      return InvalidArgumentError("camera " + std::to_string(c) + " image is " + std::to_string(g->cols) + "x" + std::to_string(g->rows) +
                                  ", its calibration " + std::to_string(m.width()) + "x" + std::to_string(m.height()));
    }
    grey[c] = *g;
  }
  DepthFrame frame;
  frame.t_ns = fs.t_ns;
  frame.pairs.resize(pairs_.size());
  std::vector<Status> status(pairs_.size());
  if (!pool_) {
    const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    pool_ = std::make_unique<WorkerPool>(std::min<int>(options_.threads > 0 ? options_.threads : hw, static_cast<int>(pairs_.size())));
  }
  pool_->Run(pairs_.size(), [&](size_t k) {
    frame.pairs[k].pair = static_cast<int>(k);
    const auto& l = grey[pairs_[k].left_camera];
    const auto& r = grey[pairs_[k].right_camera];
    if (l && r) status[k] = ComputePair(k, *l, *r, &frame.pairs[k]);
  });
  for (size_t k = 0; k < pairs_.size(); ++k) {
    if (!status[k].ok()) return status[k].WithContext("pair " + pairs_[k].Name());
    const PairResult& pr = frame.pairs[k];
    frame.points_body.insert(frame.points_body.end(), pr.points_body.begin(), pr.points_body.end());
    frame.pair_of_point.insert(frame.pair_of_point.end(), pr.points_body.size(), static_cast<float>(k));
  }
  frame.wall_ms = MsSince(t_start);
  return frame;
}

}  // namespace omni::depth
