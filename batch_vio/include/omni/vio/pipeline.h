#pragma once
// Omni-VINS over a stream of IMU samples and frame sets: the front end and the estimator wired
// together, with the run's statistics. The batch driver (RunBatchVio) and the live mode both run
// this class, so that a live run in lockstep reproduces the batch trajectory exactly.
#include <condition_variable>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "omni/vio/estimator.h"
#include "omni/vio/frontend.h"

namespace omni::vio {

struct VioConfig;
struct BatchVioSummary;

// Puts a stream ordered by stamp (a log, or a link) into the order the estimator needs: a frame
// set after the IMU samples up to its IMU time, stamp + lag (the rig's camera-IMU timeshift).
// With a positive timeshift a frame set arrives before that IMU; it waits here (the estimator
// would otherwise extrapolate the IMU to it) until an IMU sample reaches it, or until more than
// max_pending frame sets wait (an IMU gap: on without it). A lag <= 0 lets everything through as it
// comes. `emit(item)` returns Status; the first error stops and is returned.
template <typename Item>
class ImuFrameOrder {
 public:
  explicit ImuFrameOrder(int64_t lag_ns, size_t max_pending = 10) : lag_ns_(lag_ns), max_pending_(max_pending) {}
  template <typename Emit>
  Status Imu(const Item& it, int64_t t_ns, Emit&& emit) {
    OMNI_RETURN_IF_ERROR(emit(it));
    last_imu_ns_ = std::max(last_imu_ns_, t_ns);
    while (!frames_.empty() && frames_.front().first <= last_imu_ns_) OMNI_RETURN_IF_ERROR(Pop(emit));
    return Status::Ok();
  }
  // Whether a frame set stamped t_ns would go through at once (nothing to hold: the caller need
  // not make an Item that owns a copy of it).
  bool PassesNow(int64_t t_ns) const { return lag_ns_ <= 0 || (frames_.empty() && t_ns + lag_ns_ <= last_imu_ns_); }
  template <typename Emit>
  Status Frame(const Item& it, int64_t t_ns, Emit&& emit) {
    if (PassesNow(t_ns)) return emit(it);
    frames_.push_back({t_ns + lag_ns_, it});
    while (frames_.size() > max_pending_) OMNI_RETURN_IF_ERROR(Pop(emit));
    return Status::Ok();
  }
  // The end of the stream: the frame sets still waiting.
  template <typename Emit>
  Status Flush(Emit&& emit) {
    while (!frames_.empty()) OMNI_RETURN_IF_ERROR(Pop(emit));
    return Status::Ok();
  }
  size_t pending() const { return frames_.size(); }

 private:
  template <typename Emit>
  Status Pop(Emit& emit) {
    Item it = std::move(frames_.front().second);
    frames_.pop_front();
    return emit(it);
  }
  int64_t lag_ns_;
  size_t max_pending_;
  int64_t last_imu_ns_ = std::numeric_limits<int64_t>::min();
  std::deque<std::pair<int64_t, Item>> frames_;
};

class VioPipeline {
 public:
  // `cameras`: rig indices to use (empty: all). `background_window`: keyframes are optimized on a
  // thread of the pipeline's own (the live mode): AddFrameSet returns a keyframe's predicted pose
  // at once and the next frames are tracked and predicted while its window is solved; results then
  // depend on timing. Without it (batch, lockstep) everything runs in the caller's thread, in order.
  static Result<std::unique_ptr<VioPipeline>> Create(const Rig& rig, std::vector<int> cameras, const VioConfig& config, bool background_window = false);
  ~VioPipeline();
  // An IMU sample (time order; out-of-order and duplicate samples are skipped). Returns the state
  // propagated to it once initialized (the IMU-rate output).
  std::optional<NavState> AddImu(const formats::ImuSample& sample);
  // A frame set: tracked, then estimated. Nothing while initializing. With the background window
  // a keyframe's update is its prediction (window_pending); an error of its window step comes back
  // from a later call (or Flush).
  Result<std::optional<FrameUpdate>> AddFrameSet(const formats::FrameSet& frame_set);
  // Called with each keyframe's final update once its window is solved (on the window's thread
  // with the background window). Set before the first frame.
  void set_on_keyframe(std::function<void(const FrameUpdate&)> f) { on_keyframe_ = std::move(f); }
  // Keep a copy of each frame set's tracked features (last_tracked()), for the results log.
  void set_keep_tracks(bool keep) { keep_tracks_ = keep; }
  // The features of the last frame set AddFrameSet tracked (with set_keep_tracks; t_ns and
  // cameras only), shared: a writer may hold on to it.
  const std::shared_ptr<const FrontendFrame>& last_tracked() const { return last_tracked_; }
  // Waits until the background window is idle (the last keyframe optimized); its error if any.
  Status Flush();
  // The window's estimator: only while it is idle (after Flush) with the background window.
  const Estimator& estimator() const { return *estimator_; }
  // IMU gaps seen so far (> 3 periods; the summary's imu_gaps).
  int imu_gaps() const { return imu_gaps_; }
  const std::vector<int>& cameras() const { return cameras_; }
  // How far after its stamp a frame set's IMU time is (the rig's camera-IMU timeshift), ns.
  int64_t frame_imu_lag_ns() const;
  // The run so far as a summary (wall_s, log_span_s from the frames seen; failures' times relative
  // to t0_ns). With the background window: after Flush.
  BatchVioSummary Summary(double wall_s) const;
  void set_time_origin(int64_t t0_ns) { t0_ns_ = t0_ns; }
  // The front end takes its features from an oracle (Frontend::UseOracle); before the first frame set.
  void UseOracle(std::shared_ptr<const Frontend::OracleTracks> tracks) { frontend_->UseOracle(std::move(tracks)); }
  double tracking_focal_px() const { return frontend_->focal_px(); }  // Pixels per radian of the tracking images.

 private:
  VioPipeline() = default;
  // A keyframe's steps after its prediction: the front end's keyframe stage, observations, the
  // window solve; statistics.
  Status RunKeyframe(FrontendFrame frame, Estimator::Step step, std::optional<FrameUpdate>* out);
  const Rig* rig_ = nullptr;
  std::vector<int> cameras_;
  std::unique_ptr<Frontend> frontend_;
  std::unique_ptr<Estimator> estimator_;
  int64_t last_imu_ = -1, last_frame_ = -1, first_frame_ = -1, t0_ns_ = 0;
  int frames_ = 0, keyframes_ = 0, estimated_ = 0, failures_ = 0, imu_gaps_ = 0, frame_gaps_ = 0;
  std::vector<std::string> failure_messages_;
  std::vector<double> tracks_;
  double fe_ms_ = 0, kf_stage_ms_ = 0, solve_ms_ = 0, iterations_ = 0, pre_ms_ = 0, cross_matches_ = 0;
  int64_t rejected_fb_ = 0, rejected_refine_ = 0, rejected_ransac_ = 0;  // Tracks the front end dropped.
  // The background window: one keyframe job at a time.
  bool background_ = false;
  bool keep_tracks_ = false;
  std::shared_ptr<const FrontendFrame> last_tracked_;
  std::function<void(const FrameUpdate&)> on_keyframe_;
  std::thread window_thread_;
  mutable std::mutex mu_;  // Guards what follows and the keyframe statistics above.
  std::condition_variable cv_;
  struct Job {
    FrontendFrame frame;
    Estimator::Step step;
  };
  std::optional<Job> job_;      // Waiting for the window thread.
  bool window_busy_ = false;    // A keyframe job queued or running.
  bool frontend_busy_ = false;  // Its front-end stage not done yet (the next frame's tracking waits).
  bool quit_ = false;
  Status job_error_ = Status::Ok();
};

}  // namespace omni::vio
