#pragma once
// Omni-VINS over a stream of IMU samples and frame sets: the front end and the estimator wired
// together, with the run's statistics. The batch driver (RunBatchVio) and the live mode both run
// this class, so that a live run in lockstep reproduces the batch trajectory exactly.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "omni/vio/estimator.h"
#include "omni/vio/frontend.h"

namespace omni::vio {

struct VioConfig;
struct BatchVioSummary;

class VioPipeline {
 public:
  // `cameras`: rig indices to use (empty: all).
  static Result<std::unique_ptr<VioPipeline>> Create(const Rig& rig, std::vector<int> cameras, const VioConfig& config);
  // An IMU sample (time order; out-of-order and duplicate samples are skipped). Returns the state
  // propagated to it once initialized (the IMU-rate output).
  std::optional<NavState> AddImu(const formats::ImuSample& sample);
  // A frame set: tracked, then estimated. Nothing while initializing.
  Result<std::optional<FrameUpdate>> AddFrameSet(const formats::FrameSet& frame_set);
  // See Estimator::FinishKeyframe (run by the next AddFrameSet when not called).
  void FinishKeyframe() { estimator_->FinishKeyframe(); }
  const Estimator& estimator() const { return *estimator_; }
  const std::vector<int>& cameras() const { return cameras_; }
  // The run so far as a summary (wall_s, log_span_s from the frames seen; failures' times relative
  // to t0_ns).
  BatchVioSummary Summary(double wall_s) const;
  void set_time_origin(int64_t t0_ns) { t0_ns_ = t0_ns; }

 private:
  VioPipeline() = default;
  const Rig* rig_ = nullptr;
  std::vector<int> cameras_;
  std::unique_ptr<Frontend> frontend_;
  std::unique_ptr<Estimator> estimator_;
  int64_t last_imu_ = -1, last_frame_ = -1, first_frame_ = -1, t0_ns_ = 0;
  int frames_ = 0, keyframes_ = 0, estimated_ = 0, failures_ = 0, imu_gaps_ = 0, frame_gaps_ = 0;
  std::vector<std::string> failure_messages_;
  std::vector<double> tracks_;
  double fe_ms_ = 0, solve_ms_ = 0, iterations_ = 0, pre_ms_ = 0;
};

}  // namespace omni::vio
