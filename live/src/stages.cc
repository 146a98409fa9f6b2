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

constexpr size_t kReadAheadFrames = 40;    // Frame sets the replay reads ahead of its clock (2 s at 20 Hz).
constexpr size_t kOdometryBytes = 400;     // A nav_msgs/Odometry, for the recording's queue budget.
constexpr size_t kImuItemsPerFrame = 100;  // VIO's queue bound for IMU samples, per frame set it holds.

LatencyStats Percentiles(std::vector<double> v) {
  LatencyStats s;
  s.count = v.size();
  if (!v.empty()) {
    std::sort(v.begin(), v.end());
    const auto at = [&](double q) { return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))]; };
    s.p50_ms = at(0.5), s.p99_ms = at(0.99), s.max_ms = v.back();
  }
  return s;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

double RssMb() {
  long pages = 0, rss = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &rss) != 2) rss = 0;
    std::fclose(f);
  }
  return rss * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1e6;
}

Status WriteOdometryResult(ResultsWriter* results, const char* topic, const vio::NavState& s) {
  return results->Write(kOdometryBytes,
                        [topic, t = s.t_ns, s](formats::LogWriter* w) { return w->WriteOdometry(topic, t, s.T_world_imu, s.v_world, s.omega); });
}

// The reader's callbacks as source items.
template <typename Produce>
formats::LogReader::Callbacks ItemCallbacks(Produce& produce) {
  formats::LogReader::Callbacks cb;
  cb.on_imu = [&produce](const formats::ImuSample& s) {
    SourceItem it;
    it.imu = s;
    return produce(std::move(it));
  };
  cb.on_frame_set = [&produce](const formats::FrameSet& fs) {
    SourceItem it;
    it.frame = std::make_shared<const formats::FrameSet>(fs);
    return produce(std::move(it));
  };
  return cb;
}

}  // namespace

// --- Latencies, FailureLatch, WarningBoard ---

void Latencies::Add(double ms) {
  window_.push_back(ms);
  all_.push_back(ms);
}

LatencyStats Latencies::Window() {
  LatencyStats s = Percentiles(window_);
  window_.clear();
  return s;
}

LatencyStats Latencies::All() const { return Percentiles(all_); }

void FailureLatch::Set(const Status& s, const std::string& stage) {
  if (s.ok()) return;
  {
    std::lock_guard<std::mutex> l(mu_);
    if (failed_) return;
    first_ = stage.empty() ? s : s.WithContext(stage);
    failed_ = true;
  }
  for (const auto& [mu, cv] : wakers_) {
    std::lock_guard<std::mutex> l(*mu);  // The waiter checks failed() under it: no lost wake-up.
    cv->notify_all();
  }
}

Status FailureLatch::status() const {
  std::lock_guard<std::mutex> l(mu_);
  return first_;
}

void FailureLatch::WakeOnFailure(std::mutex* mu, std::condition_variable* cv) { wakers_.push_back({mu, cv}); }

void WarningBoard::Add(std::string w) {
  std::lock_guard<std::mutex> l(mu_);
  warnings_.push_back(std::move(w));
}

std::vector<std::string> WarningBoard::Take() {
  std::lock_guard<std::mutex> l(mu_);
  std::vector<std::string> w;
  w.swap(warnings_);
  return w;
}

// --- ResultsWriter ---

Result<std::unique_ptr<ResultsWriter>> ResultsWriter::Create(const std::string& out_log, const std::string& record_out, const Rig& rig) {
  auto r = std::make_unique<ResultsWriter>();
  r->enabled_ = !out_log.empty() || !record_out.empty();
  if (!out_log.empty()) {
    OMNI_ASSIGN_OR_RETURN(r->log_, formats::LogWriter::Create(out_log, rig));
  }
  return r;
}

Status ResultsWriter::Write(size_t bytes, const recorder::RecordWriter::ResultFn& write) {
  if (recorder::RecordWriter* r = recording_.load()) r->PushResult(bytes, write);
  if (!log_) return Status::Ok();
  std::lock_guard<std::mutex> l(mu_);
  return write(log_.get());
}

Status ResultsWriter::Close(const std::map<std::string, std::string>& metadata) {
  if (!log_) return Status::Ok();
  OMNI_RETURN_IF_ERROR(log_->WriteMetadata("omni_live", metadata));
  return log_->Close();
}

// --- OdometrySink ---

// ODOMETRY from a VIO state. OmniKit's world is gravity-aligned z-up and the IMU frame is taken as
// the vehicle body (FLU); MAVLink wants LOCAL_FRD / BODY_FRD: both turn by 180 deg about x.
// time_usec is the data's clock (the host's with capture); PX4 maps it with TIMESYNC, which
// the MavlinkLink answers on the same clock.
recorder::Odometry ToOdometry(const vio::NavState& s, const LiveOptions& o, uint8_t reset_counter) {
  const Eigen::Matrix3d F = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Matrix3d R = F * s.T_world_imu.rotation() * F;
  const Eigen::Vector3d p = F * s.T_world_imu.translation();
  const Eigen::Vector3d v = F * (s.T_world_imu.rotation().transpose() * s.v_world);
  const Eigen::Vector3d w = F * s.omega;
  const Eigen::Quaterniond q(R);
  recorder::Odometry m;
  m.time_usec = static_cast<uint64_t>(std::max<int64_t>(0, s.t_ns / 1000));
  m.x = static_cast<float>(p.x()), m.y = static_cast<float>(p.y()), m.z = static_cast<float>(p.z());
  m.q[0] = static_cast<float>(q.w()), m.q[1] = static_cast<float>(q.x()), m.q[2] = static_cast<float>(q.y()), m.q[3] = static_cast<float>(q.z());
  m.vx = static_cast<float>(v.x()), m.vy = static_cast<float>(v.y()), m.vz = static_cast<float>(v.z());
  m.rollspeed = static_cast<float>(w.x()), m.pitchspeed = static_cast<float>(w.y()), m.yawspeed = static_cast<float>(w.z());
  // Covariances (row-major upper triangles of 6x6): pose (x y z, roll pitch yaw) in LOCAL_FRD,
  // velocity and rates in BODY_FRD. The estimator's when it has one (its attitude perturbation
  // is world-side, so in FRD it is F d too), else the configured deviations.
  Eigen::Matrix<double, 6, 6> pose_cov = Eigen::Matrix<double, 6, 6>::Zero(), vel_cov = Eigen::Matrix<double, 6, 6>::Zero();
  pose_cov.diagonal() << Eigen::Vector3d::Constant(o.position_std_m * o.position_std_m), Eigen::Vector3d::Constant(o.angle_std_rad * o.angle_std_rad);
  vel_cov.diagonal() << Eigen::Vector3d::Constant(o.velocity_std_m_s * o.velocity_std_m_s), Eigen::Vector3d::Constant(o.angle_std_rad * o.angle_std_rad);
  if (s.has_covariance) {
    Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
    G.topLeftCorner<3, 3>() = F, G.bottomRightCorner<3, 3>() = F;
    pose_cov = G * s.covariance.topLeftCorner<6, 6>() * G.transpose();
    const Eigen::Matrix3d Rb = F * s.T_world_imu.rotation().transpose();  // World velocity -> BODY_FRD.
    vel_cov.topLeftCorner<3, 3>() = Rb * s.covariance.bottomRightCorner<3, 3>() * Rb.transpose();
  }
  for (int i = 0, k = 0; i < 6; ++i) {
    for (int j = i; j < 6; ++j, ++k) {
      m.pose_covariance[k] = static_cast<float>(pose_cov(i, j));
      m.velocity_covariance[k] = static_cast<float>(vel_cov(i, j));
    }
  }
  m.reset_counter = reset_counter;
  return m;
}

Result<std::unique_ptr<OdometrySink>> OdometrySink::Open(const LiveOptions& o) {
  std::unique_ptr<OdometrySink> s(new OdometrySink(o));
  if (!o.mavlink.empty()) {
    OMNI_ASSIGN_OR_RETURN(s->link_, recorder::MavlinkLink::Open(o.mavlink));
  }
  return s;
}

void OdometrySink::Send(const vio::NavState& s) {
  if (!link_) return;
  const auto frame = recorder::EncodeMavlink2(recorder::kMsgOdometry, recorder::EncodeOdometry(ToOdometry(s, o_, reset_counter_)), seq_++, o_.sysid, o_.compid);
  if (link_->Send(frame).ok())
    sent_.fetch_add(1, std::memory_order_relaxed);
  else
    errors_.fetch_add(1, std::memory_order_relaxed);
}

void OdometrySink::StartTimesync(std::function<int64_t()> data_clock) {
  if (link_) link_->StartTimesyncResponder(std::move(data_clock), o_.sysid, o_.compid);
}

uint64_t OdometrySink::StopTimesync() {
  if (!link_) return 0;
  link_->StopResponder();
  return link_->timesync_replies;
}

// --- DepthStage ---

Result<std::unique_ptr<DepthStage>> DepthStage::Create(const Rig& rig, const LiveOptions& o, ResultsWriter* results, FailureLatch* failure) {
  std::unique_ptr<DepthStage> d(new DepthStage(o, results, failure));
  OMNI_ASSIGN_OR_RETURN(d->kernel_, depth::DepthEstimator::Create(rig, o.depth_config.depth));
  OMNI_ASSIGN_OR_RETURN(d->world_, depth::WorldMap::Create(o.depth_config.mapping, /*cloud=*/true, !o.out_octomap.empty()));
  d->map_period_ns_ = static_cast<int64_t>(o.map_interval_s * 1e9);
  d->next_map_ns_ = HostNowNs() + d->map_period_ns_;
  failure->WakeOnFailure(&d->mu_, &d->cv_);
  return d;
}

DepthStage::~DepthStage() { Finish(); }

void DepthStage::Offer(DepthJob job) {
  std::lock_guard<std::mutex> l(mu_);
  if (slot_) ++dropped_;  // Depth is still on an older frame set: this one replaces the waiting one.
  slot_ = std::move(job);
  cv_.notify_one();
}

void DepthStage::Start() {
  thread_ = std::thread([this] { Run(); });
}

void DepthStage::Run() {
  // Depth yields to VIO: a lower priority for this thread and the pair workers it starts (Linux
  // threads inherit the nice value of their creator).
  setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), 10);
  for (;;) {
    DepthJob job;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait(l, [&] { return slot_ || done_ || failure_->failed(); });
      if (!slot_ || failure_->failed()) return;
      job = std::move(*slot_);
      slot_.reset();
    }
    if (Status s = Step(job); !s.ok()) {
      failure_->Set(s, "depth");
      return;
    }
  }
}

Status DepthStage::RunWaiting() {
  std::optional<DepthJob> job;
  {
    std::lock_guard<std::mutex> l(mu_);
    job.swap(slot_);
  }
  return job ? Step(*job) : Status::Ok();
}

void DepthStage::Finish() {
  {
    std::lock_guard<std::mutex> l(mu_);
    done_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Status DepthStage::Step(const DepthJob& job) {
  OMNI_ASSIGN_OR_RETURN(depth::DepthFrame frame, kernel_->Process(*job.frame));
  world_->Add(&frame, kernel_->pairs(), job.T_world_body);
  if (map_period_ns_ > 0 && HostNowNs() >= next_map_ns_) {
    next_map_ns_ = HostNowNs() + map_period_ns_;
    OMNI_RETURN_IF_ERROR(WriteSnapshot(job.frame->t_ns));
  }
  const size_t cloud_bytes = frame.points_body.size() * 16;
  auto cloud = std::make_shared<const depth::DepthFrame>(std::move(frame));
  OMNI_RETURN_IF_ERROR(results_->Write(cloud_bytes, [t = job.frame->t_ns, cloud](formats::LogWriter* w) {
    return w->WritePointCloud(formats::kDepthPointsTopic, t, cloud->points_body, cloud->pair_of_point, "pair", "imu");
  }));
  std::lock_guard<std::mutex> l(mu_);
  ++frames_;
  latency_.Add((HostNowNs() - job.available_ns) * 1e-6);
  return Status::Ok();
}

// The map as it grows (after a fusion): the world cloud into the results, the files replaced
// whole (written beside, then renamed: a reader never sees half a file).
Status DepthStage::WriteSnapshot(int64_t t_ns) {
  auto cloud = std::make_shared<const formats::PointCloud>(world_->Cloud());
  OMNI_RETURN_IF_ERROR(results_->Write(cloud->points.size() * 12, [t_ns, cloud](formats::LogWriter* w) {
    return w->WritePointCloud(formats::kMapPointsTopic, t_ns, cloud->points, {}, "", "world");
  }));
  OMNI_RETURN_IF_ERROR(WriteMapFiles(*cloud));
  std::lock_guard<std::mutex> l(mu_);
  ++map_updates_;
  return Status::Ok();
}

Status DepthStage::WriteMapFiles(const formats::PointCloud& cloud) {
  if (!o_.out_cloud.empty())
    OMNI_RETURN_IF_ERROR(ReplaceFileAtomically(o_.out_cloud, [&](const std::string& f) { return formats::WritePointCloud(f, cloud); }));
  if (const depth::OccupancyMap* octomap = world_->octomap()) {
    OMNI_RETURN_IF_ERROR(ReplaceFileAtomically(o_.out_octomap, [&](const std::string& f) { return octomap->WriteBinary(f); }));
  }
  return Status::Ok();
}

DepthStage::Figures DepthStage::TakeFigures() {
  std::lock_guard<std::mutex> l(mu_);
  return {frames_, dropped_, latency_.Window()};
}

void DepthStage::Count(LiveSummary* sum) {
  std::lock_guard<std::mutex> l(mu_);
  sum->depth_frames = frames_;
  sum->depth_dropped = dropped_;
  sum->map_updates = map_updates_;
  sum->depth_latency = latency_.All();
}

Status DepthStage::Close(double wall_s, LiveSummary* sum) {
  Count(sum);
  sum->depth_hz = wall_s > 0 ? sum->depth_frames / wall_s : 0;
  const formats::PointCloud cloud = world_->Cloud();
  sum->cloud_points = cloud.points.size();
  OMNI_RETURN_IF_ERROR(WriteMapFiles(cloud));
  if (const depth::OccupancyMap* octomap = world_->octomap()) sum->octomap_leaves = octomap->num_leaves(), sum->octomap_occupied = octomap->num_occupied();
  return Status::Ok();
}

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
    OMNI_RETURN_IF_ERROR(WriteOdometryResult(results_, formats::kVioOdometryTopic, up->state));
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

// --- StatusReporter ---

void StatusReporter::Start(int64_t wall0) {
  thread_ = std::thread([this, wall0] { Run(wall0); });
}

void StatusReporter::Stop() {
  finished_ = true;
  if (thread_.joinable()) thread_.join();
}

void StatusReporter::SetCapture(const recorder::RecordStatus& st) {
  {
    std::lock_guard<std::mutex> l(mu_);
    capture_line_ = st.Figures();  // The live line has its own clock; the warnings go with the live ones.
  }
  for (const std::string& w : st.warnings) warnings_->Add("capture: " + w);
}

void StatusReporter::Run(int64_t wall0) {
  int64_t last = wall0;
  double cpu_last = CpuSeconds();
  const int64_t period = static_cast<int64_t>(o_.status_interval_s * 1e9);
  while (!finished_) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (o_.stop && o_.stop->load()) stop_capture_ = true;
    const int64_t now = HostNowNs();
    if (now - last < period) continue;
    const double dt = (now - last) * 1e-9;
    const double cpu = CpuSeconds();
    LiveStatus st = Collect(now, dt);
    st.elapsed_s = (now - wall0) * 1e-9;
    st.cpu_percent = 100 * (cpu - cpu_last) / dt;
    st.rss_mb = RssMb();
    cpu_last = cpu, last = now;
    if (failure_->failed()) stop_capture_ = true;
    if (on_status_) on_status_(st);
  }
}

LiveStatus StatusReporter::Collect(int64_t /*now*/, double dt) {
  LiveStatus st;
  const VioStage::Figures v = vio_->TakeFigures();
  st.vio_hz = (v.frames - vio_last_) / dt, vio_last_ = v.frames;
  st.vio_latency = v.latency, st.track_latency = v.track, st.window_latency = v.window;
  st.vio_queue = v.queue;
  if (depth_) {
    const DepthStage::Figures d = depth_->TakeFigures();
    st.depth_hz = (d.frames - depth_last_) / dt, depth_last_ = d.frames;
    st.depth_latency = d.latency;
    st.depth_dropped = d.dropped;
  }
  const uint64_t sent = odometry_->sent();
  st.odometry_hz = (sent - odometry_last_) / dt, odometry_last_ = sent;
  {
    std::lock_guard<std::mutex> l(mu_);
    st.capture = capture_line_;
  }
  st.warnings = warnings_->Take();
  if (v.dropped > dropped_reported_) {
    st.warnings.push_back(fmt::format("vio: {} frame sets dropped, its queue full ({} sets behind)", v.dropped - dropped_reported_, o_.max_vio_queue_frames));
    dropped_reported_ = v.dropped;
  }
  return st;
}

// --- ReplaySource ---

Status ReplaySource::Run(int64_t wall0, const std::function<Status(SourceItem)>& push) { return o_.lockstep ? RunLockstep(push) : RunPaced(wall0, push); }

int64_t ReplaySource::DataNow(int64_t wall0) const {
  if (o_.lockstep) return data_now_.load();
  return t_first_ + static_cast<int64_t>((HostNowNs() - wall0) * o_.rate);
}

Status ReplaySource::RunLockstep(const std::function<Status(SourceItem)>& push) {
  const auto produce = [&](SourceItem it) {
    it.available_ns = HostNowNs();
    data_now_.store(it.t_ns());
    return push(std::move(it));
  };
  const formats::LogReader::Callbacks cb = ItemCallbacks(produce);
  return reader_->Read(cb, 0, EndNs());
}

int64_t ReplaySource::Pace(int64_t wall0, int64_t t_ns) const {
  const int64_t due = wall0 + static_cast<int64_t>((t_ns - t_first_) / o_.rate);
  for (int64_t now = HostNowNs(); now < due; now = HostNowNs()) {
    if (o_.stop && o_.stop->load()) break;
    recorder::SleepUntilNs(std::min<int64_t>(due, now + 50'000'000));  // Slices: a stop is seen within 50 ms.
  }
  return std::max(due, wall0);
}

Status ReplaySource::RunPaced(int64_t wall0, const std::function<Status(SourceItem)>& push) {
  // The reader runs ahead of the replay clock on its own thread, so that a chunk's decompression
  // does not hold frames back past their time as a camera would not.
  std::mutex mu;
  std::condition_variable cv;
  std::deque<SourceItem> ahead;
  size_t ahead_frames = 0;
  bool done = false, quit = false;
  Status read = Status::Ok();
  const auto produce = [&](SourceItem it) -> Status {
    std::unique_lock<std::mutex> l(mu);
    cv.wait(l, [&] { return ahead_frames < kReadAheadFrames || quit; });
    if (quit) return CancelledError("stopped");
    ahead_frames += it.frame != nullptr;
    ahead.push_back(std::move(it));
    cv.notify_all();
    return Status::Ok();
  };
  const formats::LogReader::Callbacks cb = ItemCallbacks(produce);
  std::thread reader([&] {
    Status r = reader_->Read(cb, 0, EndNs());
    std::lock_guard<std::mutex> l(mu);
    read = r;
    done = true;
    cv.notify_all();
  });
  // The pacer: each item leaves when the replay clock reaches its stamp.
  for (;;) {
    SourceItem it;
    {
      std::unique_lock<std::mutex> l(mu);
      cv.wait(l, [&] { return !ahead.empty() || done; });
      if (ahead.empty()) break;
      it = std::move(ahead.front());
      ahead.pop_front();
      ahead_frames -= it.frame != nullptr;
      cv.notify_all();
    }
    it.available_ns = Pace(wall0, it.t_ns());
    if (!push(std::move(it)).ok()) {  // Stopped, or a stage failed (the failure latch says why).
      std::lock_guard<std::mutex> l(mu);
      quit = true;
      cv.notify_all();
      break;
    }
  }
  reader.join();
  return read;
}

}  // namespace omni::live::internal
