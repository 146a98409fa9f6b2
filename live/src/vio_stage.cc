// VioStage: Omni-VINS on every IMU sample and frame set, the pose out as soon as it is predicted.
#include "stages.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"

namespace omni::live::internal {
namespace {

using recorder::HostNowNs;

constexpr size_t kOdometryBytes = 400;     // A nav_msgs/Odometry, for the recording's queue budget.
constexpr size_t kImuItemsPerFrame = 100;  // VIO's queue bound for IMU samples, per frame set it holds.

Status WriteOdometryResult(ResultsWriter* results, const char* topic, const vio::NavState& s) {
  return results->Write(kOdometryBytes,
                        [topic, t = s.t_ns, s](formats::LogWriter* w) { return w->WriteOdometry(topic, t, s.T_world_imu, s.v_world, s.omega); });
}

}  // namespace

// --- VioStage ---

Result<std::unique_ptr<VioStage>> VioStage::Create(const Rig& rig, const LiveOptions& o, int64_t t_first, ResultsWriter* results, OdometrySink* odometry,
                                                   DepthStage* depth, WarningBoard* warnings, FailureLatch* failure) {
  std::unique_ptr<VioStage> v(new VioStage(o, results, odometry, depth, warnings, failure));
  OMNI_ASSIGN_OR_RETURN(v->vio_, vio::VioPipeline::Create(rig, o.cameras, o.vio, /*background_window=*/!o.lockstep));
  v->rig_ = std::make_shared<const Rig>(rig);
  v->vio_->set_keep_tracks(results->enabled());
  v->vio_->set_time_origin(t_first);
  v->vio_->set_on_keyframe([p = v.get()](const vio::FrameUpdate& k) {  // On the window's thread.
    std::lock_guard<std::mutex> l(p->mu_);
    p->window_.Add(k.keyframe_stage_ms + k.estimator_ms);
  });
  // A frame set goes to VIO after the IMU up to its IMU time (a positive camera-IMU timeshift puts
  // that after its stamp).
  v->order_ = std::make_unique<vio::ImuFrameOrder<SourceItem>>(v->vio_->frame_imu_lag_ns());
  v->odometry_period_ns_ = o.odometry_rate_hz > 0 ? static_cast<int64_t>(1e9 / o.odometry_rate_hz) : 0;
  failure->WakeOnFailure(&v->mu_, &v->cv_);
  return v;
}

VioStage::~VioStage() { Finish(); }

Status VioStage::Push(SourceItem it) {
  if (o_.stop && o_.stop->load()) return CancelledError("stopped");
  if (it.frame) {
    std::lock_guard<std::mutex> l(mu_);
    ++frame_sets_;
    if (first_frame_ < 0) first_frame_ = it.frame->t_ns;
    last_frame_ = it.frame->t_ns;
  }
  if (o_.lockstep) {  // Each item through VIO and depth before the next is read.
    OMNI_RETURN_IF_ERROR(Step(it));
    return depth_ ? depth_->RunWaiting() : Status::Ok();
  }
  if (failure_->failed()) return failure_->status();
  std::lock_guard<std::mutex> l(mu_);
  // VIO sees every sample and frame set unless it falls a whole queue behind (it cannot keep up
  // at all): then new ones are dropped and counted, so that memory stays bounded.
  if (it.frame ? queued_frames_ >= o_.max_vio_queue_frames : queue_.size() >= kImuItemsPerFrame * o_.max_vio_queue_frames) {
    ++(it.frame ? dropped_ : imu_dropped_);
    return Status::Ok();
  }
  queued_frames_ += it.frame != nullptr;
  queue_peak_ = std::max(queue_peak_, queued_frames_);
  queue_.push_back(std::move(it));
  cv_.notify_one();
  return Status::Ok();
}

void VioStage::Start() {
  thread_ = std::thread([this] { Run(); });
}

void VioStage::Run() {
  SourceItem it;
  while (Next(&it)) {
    if (Status s = Step(it); !s.ok()) {
      failure_->Set(s, "vio");
      return;
    }
  }
  if (failure_->failed()) return;
  // The frame sets still waiting for IMU.
  if (Status s = order_->Flush([this](const SourceItem& i) { return Apply(i); }); !s.ok()) failure_->Set(s, "vio");
}

bool VioStage::Next(SourceItem* it) {
  const int64_t imu_wait_ns = static_cast<int64_t>(o_.imu_wait_ms * 1e6);
  std::unique_lock<std::mutex> l(mu_);
  for (;;) {
    cv_.wait(l, [&] { return !queue_.empty() || source_done_ || failure_->failed(); });
    if (queue_.empty() || failure_->failed()) return false;
    // With capture, a frame set waits (up to imu_wait) for the IMU to reach its stamp: IMU
    // samples queued behind it go first. A replayed log comes in time order already.
    auto pick = queue_.begin();
    const SourceItem& front = queue_.front();
    if (o_.capture && front.frame && front.frame->t_ns > last_imu_ns_ && !source_done_) {
      pick = std::find_if(queue_.begin(), queue_.end(), [](const SourceItem& i) { return i.imu.has_value(); });
      if (pick == queue_.end()) {
        const int64_t until = front.available_ns + imu_wait_ns;
        if (HostNowNs() < until) {
          cv_.wait_for(l, std::chrono::nanoseconds(until - HostNowNs()));
          continue;
        }
        pick = queue_.begin();  // Waited long enough (an IMU gap): on without it.
      }
    }
    *it = std::move(*pick);
    queue_.erase(pick);
    queued_frames_ -= it->frame != nullptr;
    return true;
  }
}

void VioStage::Finish() {
  if (finished_) return;
  finished_ = true;
  {
    std::lock_guard<std::mutex> l(mu_);
    source_done_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Status VioStage::FlushLockstep() {
  return order_->Flush([this](const SourceItem& it) -> Status {
    OMNI_RETURN_IF_ERROR(Apply(it));
    return depth_ ? depth_->RunWaiting() : Status::Ok();
  });
}

Status VioStage::Step(const SourceItem& it) {
  const auto apply = [this](const SourceItem& i) { return Apply(i); };
  return it.imu ? order_->Imu(it, it.imu->t_ns, apply) : order_->Frame(it, it.frame->t_ns, apply);
}

// The same calls, in the same order, as RunBatchVio.
Status VioStage::Apply(const SourceItem& it) { return it.imu ? ApplyImu(*it.imu) : ApplyFrame(it); }

Status VioStage::ApplyImu(const formats::ImuSample& s) {
  const int gaps = vio_->imu_gaps();
  const std::optional<vio::NavState> st = vio_->AddImu(s);
  if (vio_->imu_gaps() > gaps) {  // The pipeline's rule (> 3 periods), reported as it happens.
    {
      std::lock_guard<std::mutex> l(mu_);
      imu_gaps_ = static_cast<uint64_t>(vio_->imu_gaps());
    }
    warnings_->Add(fmt::format("vio: imu gap of {:.3f} s", (s.t_ns - last_imu_ns_) * 1e-9));
  }
  last_imu_ns_ = std::max(last_imu_ns_, s.t_ns);
  if (st && odometry_period_ns_ > 0 && s.t_ns >= next_odometry_ns_) {  // IMU-propagated ODOMETRY between frames.
    next_odometry_ns_ = s.t_ns + odometry_period_ns_;
    odometry_->Send(*st);
    vio::NavState at_sample = *st;
    at_sample.t_ns = s.t_ns;
    OMNI_RETURN_IF_ERROR(WriteOdometryResult(results_, formats::kVioImuOdometryTopic, at_sample));
  }
  return Status::Ok();
}

Status VioStage::ApplyFrame(const SourceItem& it) {
  OMNI_ASSIGN_OR_RETURN(std::optional<vio::FrameUpdate> up, vio_->AddFrameSet(*it.frame));
  if (results_->enabled()) {  // The features as tracked, for inspection (as omni vio's results log).
    std::shared_ptr<const vio::FrontendFrame> tracks = vio_->last_tracked();
    size_t n = 0;
    for (const auto& c : tracks->cameras) n += c.size();
    OMNI_RETURN_IF_ERROR(results_->Write(formats::kTrackPointBytes * n, [tracks, rig = rig_, cams = vio_->cameras()](formats::LogWriter* w) {
      return vio::WriteTracks(w, formats::kVioTracksTopic, *tracks, *rig, cams);
    }));
  }
  if (up) {
    OMNI_RETURN_IF_ERROR(results_->Write(kOdometryBytes + 200, [s = up->state](formats::LogWriter* w) { return vio::WriteFrameState(w, s); }));
    if (up->reinitialized) odometry_->Reinitialized();
    odometry_->Send(up->state);  // Outside mu_: a slow link must not stall the capture callbacks that take it.
    next_odometry_ns_ = up->state.t_ns + odometry_period_ns_;
  }
  {
    std::lock_guard<std::mutex> l(mu_);
    ++frames_;
    if (!up) return Status::Ok();
    ++estimated_;
    if (it.frame->t_ns > last_imu_ns_) ++frames_without_imu_;
    latency_.Add((HostNowNs() - it.available_ns) * 1e-6);
    track_.Add(up->track_ms);
  }
  if (up->reinitialized) warnings_->Add("vio: re-initialized (" + up->failure + ")");
  trajectory_.push_back({up->state.t_ns, up->state.T_world_imu});  // IMU clock (stamp + timeshift).
  if (depth_) depth_->Offer(DepthJob{it.frame, up->state.T_world_imu, it.available_ns});
  return Status::Ok();
}

VioStage::Figures VioStage::TakeFigures() {
  std::lock_guard<std::mutex> l(mu_);
  return {frames_, dropped_, queued_frames_, latency_.Window(), track_.Window(), window_.Window()};
}

void VioStage::Count(LiveSummary* sum) {
  std::lock_guard<std::mutex> l(mu_);
  sum->frame_sets = frame_sets_;
  sum->vio_frames = frames_;
  sum->vio_estimated = estimated_;
  sum->vio_dropped = dropped_;
  sum->imu_dropped = imu_dropped_;
  sum->vio_queue_peak = queue_peak_;
  sum->frames_without_imu = frames_without_imu_;
  sum->imu_gaps = imu_gaps_;
  sum->log_span_s = first_frame_ >= 0 ? (last_frame_ - first_frame_) * 1e-9 : 0;
  sum->vio_latency = latency_.All();
  sum->track_latency = track_.All();
  sum->window_latency = window_.All();
}

Status VioStage::Close(int64_t wall0, LiveSummary* sum) {
  OMNI_RETURN_IF_ERROR(vio_->Flush().WithContext("vio"));
  sum->wall_s = (HostNowNs() - wall0) * 1e-9;
  Count(sum);
  sum->vio = vio_->Summary(sum->wall_s);
  return Status::Ok();
}

}  // namespace omni::live::internal
