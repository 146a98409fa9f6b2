#include "omni/vio/batch_vio.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/ros2_messages.h"
#include "omni/formats/trajectory_io.h"
#include "omni/vio/pipeline.h"

namespace omni::vio {

Status VioConfig::Validate() const {
  OMNI_RETURN_IF_ERROR(frontend.Validate());
  return estimator.Validate();
}

std::string BatchVioSummary::BriefReport() const {
  std::string s = fmt::format("frames: {} ({} keyframes, {} with an estimate)\n", frames, keyframes, estimated);
  s += "tracks per frame:";
  for (size_t k = 0; k < cameras.size(); ++k) s += fmt::format(" cam{} {:.1f}", cameras[k], mean_tracks[k]);
  s += fmt::format("; cross-camera matches per keyframe {:.1f}", mean_cross);
  s += fmt::format("\ntracks dropped: {} at the forward-backward check, {} at re-alignment, {} by RANSAC", rejected_fb, rejected_refine, rejected_ransac);
  s += fmt::format("\nfront end {:.2f} ms/frame; preintegration {:.3f} ms/frame; solver {:.2f} ms/keyframe, {:.1f} iterations\n", frontend_ms,
                   preintegration_ms, solve_ms, mean_iterations);
  s += fmt::format("initialized {}; failures (re-initialized): {}\n", started_moving ? "in motion" : "at rest", failures);
  for (const auto& m : failure_messages) s += "  " + m + "\n";
  if (imu_gaps || frame_gaps) s += fmt::format("gaps: {} in the IMU, {} in the images\n", imu_gaps, frame_gaps);
  if (time_offset_estimated) {
    s += fmt::format("time offset (estimated): {:+.2f} ms (t_imu = t_cam + offset; {:+.2f} ms beyond the calibration's)\n", calibration.time_offset_s * 1e3,
                     calibration.td_s * 1e3);
  }
  if (extrinsics_estimated) {
    s += "extrinsics (estimated), change from the calibration:";
    for (size_t k = 0; k < cameras.size() && k < extrinsic_change_m.size(); ++k) {
      s += fmt::format(" cam{} {:.1f} mm {:.2f} deg", cameras[k], extrinsic_change_m[k] * 1e3, extrinsic_change_deg[k]);
    }
    s += "\n";
  }
  if (skipped.count) s += skipped.Summary() + "\n";
  s += fmt::format("{:.1f} s of log in {:.1f} s: {:.1f}x real time\n", log_span_s, wall_s, wall_s > 0 ? log_span_s / wall_s : 0.0);
  return s;
}

Status WriteFrameState(formats::LogWriter* log, const NavState& s) {
  OMNI_RETURN_IF_ERROR(log->WriteOdometry(formats::kVioOdometryTopic, s.t_ns, s.T_world_imu, s.v_world, s.omega));
  OMNI_RETURN_IF_ERROR(log->WriteVector3(formats::kVioGyroBiasTopic, s.t_ns, s.bg, "imu"));
  return log->WriteVector3(formats::kVioAccelBiasTopic, s.t_ns, s.ba, "imu");
}

Status WriteTracks(formats::LogWriter* log, const std::string& topic, const FrontendFrame& f, const Rig& rig, const std::vector<int>& cameras) {
  std::vector<formats::TrackPoint> points;
  for (size_t k = 0; k < f.cameras.size(); ++k) {
    const CameraModel& model = *rig.cameras[cameras[k]].model;
    for (const Feature& ft : f.cameras[k]) {
      Eigen::Vector2d uv;
      if (!model.Project(ft.bearing, &uv)) uv.setConstant(std::numeric_limits<double>::quiet_NaN());
      points.push_back({ft.bearing.cast<float>(), uv.cast<float>(), static_cast<uint32_t>(ft.id), static_cast<uint16_t>(std::min(ft.age, 65535)),
                        static_cast<uint16_t>(cameras[k])});
    }
  }
  return log->WritePointCloud2(topic, f.t_ns, formats::EncodeTracks(f.t_ns, points));
}

namespace {

Result<std::shared_ptr<const Frontend::OracleTracks>> ReadOracleTracks(const formats::LogReader& reader) {
  auto tracks = std::make_shared<Frontend::OracleTracks>();
  formats::McapIndexedReader::MessageFilter filter;
  filter.topics = {formats::kSimTracksTopic};
  OMNI_RETURN_IF_ERROR(reader.mcap().ReadMessages(filter, [&](const formats::mcap::Channel&, const formats::mcap::Message& m) -> Status {
    OMNI_ASSIGN_OR_RETURN(formats::ros2::PointCloud2 pc, formats::ros2::Decode<formats::ros2::PointCloud2>(m.data));
    OMNI_ASSIGN_OR_RETURN(std::vector<formats::TrackPoint> points, formats::DecodeTracks(pc));
    (*tracks)[formats::ros2::TimeToNs(pc.header.stamp)] = std::move(points);
    return Status::Ok();
  }));
  if (tracks->empty())
    return NotFoundError(std::string("--oracle-tracks: the log has no ") + formats::kSimTracksTopic + " (omni sim --oracle-tracks N writes it)");
  return std::shared_ptr<const Frontend::OracleTracks>(std::move(tracks));
}

}  // namespace

Rig CalibratedRig(const Rig& rig, const BatchVioSummary& sum) {
  Rig out = rig;
  for (size_t k = 0; k < sum.cameras.size() && k < sum.calibration.T_imu_cam.size(); ++k)
    out.cameras[sum.cameras[k]].T_cam_imu = sum.calibration.T_imu_cam[k].Inverse();
  for (int c = 1; c < out.num_cameras(); ++c) {
    RigCamera& cam = out.cameras[c];
    if (cam.T_cn_cnm1 && cam.T_cam_imu && out.cameras[c - 1].T_cam_imu) cam.T_cn_cnm1 = *cam.T_cam_imu * out.cameras[c - 1].T_cam_imu->Inverse();
  }
  for (RigCamera& cam : out.cameras) cam.timeshift_cam_imu_s = sum.calibration.time_offset_s;
  return out;
}

Result<std::unique_ptr<VioPipeline>> VioPipeline::Create(const Rig& rig, std::vector<int> cams, const VioConfig& config, bool background_window) {
  OMNI_RETURN_IF_ERROR(config.Validate());
  std::unique_ptr<VioPipeline> p(new VioPipeline());
  if (cams.empty()) {
    for (int i = 0; i < rig.num_cameras(); ++i) cams.push_back(i);
  }
  p->rig_ = &rig;
  p->cameras_ = cams;
  OMNI_ASSIGN_OR_RETURN(p->frontend_, Frontend::Create(rig, cams, config.frontend));
  OMNI_ASSIGN_OR_RETURN(p->estimator_, Estimator::Create(rig, cams, p->frontend_->focal_px(), config.estimator));
  // The gyro predicts the tracks (the IMU samples and the head are read on the caller's thread).
  const Estimator* est = p->estimator_.get();
  p->frontend_->set_rotation_predictor([est](int64_t t0, int64_t t1) { return est->RotationBetweenFrames(t0, t1); });
  p->tracks_.assign(cams.size(), 0.0);
  p->background_ = background_window;
  if (background_window) {
    VioPipeline* self = p.get();
    p->window_thread_ = std::thread([self] {
      std::unique_lock<std::mutex> l(self->mu_);
      for (;;) {
        self->cv_.wait(l, [&] { return self->quit_ || self->job_; });
        if (!self->job_) return;
        Job job = std::move(*self->job_);
        self->job_.reset();
        l.unlock();
        std::optional<FrameUpdate> done;
        const Status s = self->RunKeyframe(std::move(job.frame), std::move(job.step), &done);
        l.lock();
        if (!s.ok() && self->job_error_.ok()) self->job_error_ = s;
        self->window_busy_ = self->frontend_busy_ = false;
        self->cv_.notify_all();
      }
    });
  }
  return p;
}

VioPipeline::~VioPipeline() {
  if (!window_thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> l(mu_);
    quit_ = true;
  }
  cv_.notify_all();
  window_thread_.join();
}

Status VioPipeline::Flush() {
  std::unique_lock<std::mutex> l(mu_);
  cv_.wait(l, [&] { return !window_busy_; });
  return job_error_;
}

std::optional<NavState> VioPipeline::AddImu(const formats::ImuSample& s) {
  if (last_imu_ >= 0 && s.t_ns <= last_imu_) return std::nullopt;  // Out of order or duplicate: skipped.
  if (last_imu_ >= 0 && rig_->imu && rig_->imu->update_rate_hz > 0 && (s.t_ns - last_imu_) * 1e-9 > 3.0 / rig_->imu->update_rate_hz) ++imu_gaps_;
  last_imu_ = s.t_ns;
  estimator_->AddImu(s);
  if (!estimator_->initialized()) return std::nullopt;
  return estimator_->Propagate(s.t_ns);
}

Result<std::optional<FrameUpdate>> VioPipeline::AddFrameSet(const formats::FrameSet& fs) {
  if (background_) {  // The last keyframe's front-end stage must be done before this frame is tracked.
    std::unique_lock<std::mutex> l(mu_);
    cv_.wait(l, [&] { return !frontend_busy_; });
    OMNI_RETURN_IF_ERROR(job_error_);
  }
  ++frames_;
  if (last_frame_ >= 0 && (fs.t_ns - last_frame_) > 75'000'000) ++frame_gaps_;  // > 1.5 periods at 20 Hz.
  last_frame_ = fs.t_ns;
  if (first_frame_ < 0) first_frame_ = fs.t_ns;
  OMNI_ASSIGN_OR_RETURN(FrontendFrame ff, frontend_->Process(fs));
  if (keep_tracks_) {
    auto tracked = std::make_shared<FrontendFrame>();
    tracked->t_ns = ff.t_ns, tracked->cameras = ff.cameras;
    last_tracked_ = std::move(tracked);
  }
  fe_ms_ += ff.ms;
  rejected_fb_ += ff.rejected_fb;
  for (size_t k = 0; k < ff.cameras.size(); ++k) tracks_[k] += static_cast<double>(ff.cameras[k].size());
  const double track_ms = ff.ms;
  const auto t_est = std::chrono::steady_clock::now();
  OMNI_ASSIGN_OR_RETURN(Estimator::Step step, estimator_->Predict(ff));
  if (background_ && step.keyframe && !step.first) {
    // A keyframe needs the window: wait for the previous one's solve, then predict again from its
    // optimized state (as without the background window).
    bool waited = false;
    {
      std::unique_lock<std::mutex> l(mu_);
      waited = window_busy_;
      cv_.wait(l, [&] { return !window_busy_; });
      OMNI_RETURN_IF_ERROR(job_error_);
    }
    if (waited) {
      OMNI_ASSIGN_OR_RETURN(step, estimator_->Predict(ff));
    }
  }
  if (!step.update) return std::optional<FrameUpdate>();
  ++estimated_;
  if (!step.keyframe) {
    pre_ms_ += step.update->preintegration_ms;
    const double predict_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_est).count();
    FrameUpdate up = *step.update;
    up.track_ms = track_ms;
    up.estimator_ms = predict_ms;
    return std::optional<FrameUpdate>(up);
  }
  estimator_->AddKeyframe(&step);
  pre_ms_ += step.update->preintegration_ms;
  const double predict_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_est).count();
  if (!background_ || step.first) {
    std::optional<FrameUpdate> up;
    OMNI_RETURN_IF_ERROR(RunKeyframe(std::move(ff), std::move(step), &up));
    up->track_ms = track_ms;
    up->estimator_ms += predict_ms;
    return up;
  }
  FrameUpdate predicted = *step.update;  // Its window is solved on the window thread.
  predicted.track_ms = track_ms;
  predicted.estimator_ms = predict_ms;
  {
    std::lock_guard<std::mutex> l(mu_);
    window_busy_ = frontend_busy_ = true;
    job_ = Job{std::move(ff), std::move(step)};
  }
  cv_.notify_all();
  return std::optional<FrameUpdate>(predicted);
}

Status VioPipeline::RunKeyframe(FrontendFrame frame, Estimator::Step step, std::optional<FrameUpdate>* out) {
  const auto t0 = std::chrono::steady_clock::now();
  const double before = frame.ms;
  OMNI_RETURN_IF_ERROR(frontend_->CompleteKeyframe(&frame));
  const double kf_stage_ms = frame.ms - before;
  estimator_->Observe(frame);
  if (background_) {  // The front end is free for the next frame.
    std::lock_guard<std::mutex> l(mu_);
    frontend_busy_ = false;
    cv_.notify_all();
  }
  FrameUpdate up = estimator_->Optimize(std::move(step));
  up.keyframe_stage_ms = kf_stage_ms;
  up.estimator_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() - kf_stage_ms;
  std::unique_lock<std::mutex> l(mu_, std::defer_lock);
  if (background_) l.lock();
  kf_stage_ms_ += kf_stage_ms;
  cross_matches_ += static_cast<double>(frame.cross.size());
  rejected_refine_ += frame.rejected_refine, rejected_ransac_ += frame.rejected_ransac;
  ++keyframes_, solve_ms_ += up.solve_ms, iterations_ += up.iterations;
  if (up.reinitialized) {
    ++failures_;
    const std::string m = fmt::format("t = {:.2f} s: {}", (frame.t_ns - t0_ns_) * 1e-9, up.failure);
    LogWarning("vio: {}; re-initialized", m);
    if (failure_messages_.size() < 5) failure_messages_.push_back(m);
  }
  if (l.owns_lock()) l.unlock();
  if (on_keyframe_) on_keyframe_(up);
  *out = up;
  return Status::Ok();
}

int64_t VioPipeline::frame_imu_lag_ns() const { return std::llround(rig_->cameras[cameras_.front()].timeshift_cam_imu_s * 1e9); }

BatchVioSummary VioPipeline::Summary(double wall_s) const {
  std::lock_guard<std::mutex> l(mu_);
  BatchVioSummary sum;
  sum.cameras = cameras_;
  sum.frames = frames_, sum.keyframes = keyframes_, sum.estimated = estimated_;
  sum.failures = failures_, sum.failure_messages = failure_messages_;
  sum.imu_gaps = imu_gaps_, sum.frame_gaps = frame_gaps_;
  sum.started_moving = !estimator_->still_start();
  sum.mean_tracks = tracks_;
  for (double& m : sum.mean_tracks) m /= std::max(1, frames_);
  sum.frontend_ms = (fe_ms_ + kf_stage_ms_) / std::max(1, frames_);
  sum.preintegration_ms = pre_ms_ / std::max(1, estimated_);
  if (keyframes_) sum.solve_ms = solve_ms_ / keyframes_, sum.mean_iterations = iterations_ / keyframes_, sum.mean_cross = cross_matches_ / keyframes_;
  sum.rejected_fb = rejected_fb_, sum.rejected_refine = rejected_refine_, sum.rejected_ransac = rejected_ransac_;
  sum.wall_s = wall_s;
  sum.log_span_s = first_frame_ >= 0 ? (last_frame_ - first_frame_) * 1e-9 : 0;  // The images' span (IMU may cover more).
  sum.extrinsics_estimated = estimator_->options().estimate_extrinsics, sum.time_offset_estimated = estimator_->options().estimate_time_offset;
  sum.calibration = estimator_->calibration();
  for (size_t k = 0; k < cameras_.size(); ++k) {
    const SE3 d = *rig_->cameras[cameras_[k]].T_cam_imu * sum.calibration.T_imu_cam[k];  // Estimated camera in the calibrated one's frame.
    sum.extrinsic_change_m.push_back(d.translation().norm());
    sum.extrinsic_change_deg.push_back(LogSO3(d.so3()).norm() * 180.0 / M_PI);
  }
  return sum;
}

namespace {

// What RunBatchVio checks before any work.
Status CheckBatchVioOptions(const BatchVioOptions& o) {
  OMNI_RETURN_IF_ERROR(o.config.Validate());
  if (o.out_tum.empty() && o.out_log.empty()) return InvalidArgumentError("nothing to write: give --out and/or --out-log");
  OMNI_RETURN_IF_ERROR(CheckOutputPaths({o.out_tum, o.out_log, o.out_camchain}));  // Before the work, not after it.
  if (!(o.oracle_noise_px >= 0 && o.oracle_noise_px <= 100)) {
    return InvalidArgumentError(fmt::format("--oracle-noise: {} px (0..100)", o.oracle_noise_px));
  }
  if (o.oracle_noise_px > 0 && !o.oracle_tracks) return InvalidArgumentError("--oracle-noise: needs --oracle-tracks (it perturbs the oracle's observations)");
  if (!o.out_camchain.empty() && !o.config.estimator.estimate_extrinsics && !o.config.estimator.estimate_time_offset) {
    return InvalidArgumentError("--out-camchain: nothing is estimated (set estimator.estimate_extrinsics and/or estimator.estimate_time_offset)");
  }
  if (o.start_s < 0) return InvalidArgumentError("--start must be >= 0");
  return Status::Ok();
}

// The rig to run on: the log's, its cameras from --camchain (the images' sizes must match) and its
// IMU from --imu where given, its extrinsics checked.
Result<Rig> RigToRun(const formats::LogReader& reader, const BatchVioOptions& o) {
  if (!reader.rig().ok()) return reader.rig().status();
  Rig rig = *reader.rig();
  if (!o.camchain.empty()) {
    OMNI_ASSIGN_OR_RETURN(Rig cal, LoadKalibrCamchain(o.camchain));
    if (cal.num_cameras() != rig.num_cameras()) {
      return InvalidArgumentError(fmt::format("{}: {} cameras, the log has {}", o.camchain, cal.num_cameras(), rig.num_cameras()));
    }
    for (int c = 0; c < rig.num_cameras(); ++c) {
      const CameraModel& a = *cal.cameras[c].model;
      const CameraModel& b = *rig.cameras[c].model;
      if (a.width() != b.width() || a.height() != b.height()) {
        return InvalidArgumentError(
            fmt::format("{}: {} is {}x{}, the log's images are {}x{}", o.camchain, cal.cameras[c].name, a.width(), a.height(), b.width(), b.height()));
      }
    }
    rig.cameras = cal.cameras;
  }
  if (!o.imu.empty()) {
    OMNI_ASSIGN_OR_RETURN(rig.imu, LoadKalibrImu(o.imu));  // A shipped file from any folder.
  }
  OMNI_RETURN_IF_ERROR(CheckRigExtrinsics(rig, o.camchain.empty() ? o.log_path + " (its rig)" : o.camchain, o.strict));
  return rig;
}

// The pipeline on that rig, with the log's oracle tracks (perturbed where asked) when asked.
Result<std::unique_ptr<VioPipeline>> CreatePipeline(const Rig& rig, formats::LogReader& reader, const BatchVioOptions& o) {
  // A rig the estimator cannot use is named where it came from: the log's, or --camchain's file.
  Result<std::unique_ptr<VioPipeline>> created = VioPipeline::Create(rig, o.cameras, o.config);
  if (!created.ok()) return created.status().WithContext(o.camchain.empty() ? "the log's rig" : o.camchain);
  std::unique_ptr<VioPipeline> vio = std::move(created).value();
  if (o.oracle_tracks) {
    OMNI_ASSIGN_OR_RETURN(auto oracle, ReadOracleTracks(reader));
    if (o.oracle_noise_px > 0) {
      oracle = std::make_shared<const Frontend::OracleTracks>(Frontend::WithNoise(*oracle, o.oracle_noise_px, vio->tracking_focal_px(), o.oracle_seed));
    }
    vio->UseOracle(std::move(oracle));
  }
  return vio;
}

// The results log's last words: the run's metadata (the keyframes, the estimated offset and
// camchain), then closed.
Status FinishResultsLog(formats::LogWriter* out, const BatchVioOptions& o, const BatchVioSummary& sum, const Rig& calibrated) {
  std::map<std::string, std::string> meta = {{"source", o.log_path}, {"keyframes", std::to_string(sum.keyframes)}};
  if (sum.time_offset_estimated) meta["time_offset_s"] = fmt::format("{:.6f}", sum.calibration.time_offset_s);
  if (sum.extrinsics_estimated) meta["camchain"] = ToKalibrCamchainYaml(calibrated);
  OMNI_RETURN_IF_ERROR(out->WriteMetadata("omni_vio", meta));
  return out->Close();
}

}  // namespace

Result<BatchVioSummary> RunBatchVio(const BatchVioOptions& o) {
  OMNI_RETURN_IF_ERROR(CheckBatchVioOptions(o));
  formats::LogReaderOptions read_options;
  read_options.strict = o.strict;
  OMNI_ASSIGN_OR_RETURN(auto reader, formats::LogReader::Open(o.log_path, read_options));
  OMNI_RETURN_IF_ERROR(formats::CheckLogIntact(*reader, o.log_path, o.allow_damaged));
  OMNI_ASSIGN_OR_RETURN(const Rig rig, RigToRun(*reader, o));
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<VioPipeline> vio, CreatePipeline(rig, *reader, o));
  std::unique_ptr<formats::LogWriter> out;
  if (!o.out_log.empty()) {
    OMNI_ASSIGN_OR_RETURN(out, formats::LogWriter::Create(o.out_log, rig));
    vio->set_keep_tracks(true);
  }
  std::vector<formats::StampedPose> traj;
  int64_t t_first = 0, t_last = 0;
  if (const auto& st = reader->mcap().statistics()) t_first = static_cast<int64_t>(st->message_start_time), t_last = static_cast<int64_t>(st->message_end_time);
  vio->set_time_origin(t_first);
  const auto wall0 = std::chrono::steady_clock::now();
  int keyframes = 0;
  // Frame sets wait for their IMU (a positive timeshift), holding their images.
  struct Item {
    std::optional<formats::ImuSample> imu;
    std::shared_ptr<const formats::FrameSet> frame;
  };
  ImuFrameOrder<Item> order(vio->frame_imu_lag_ns());
  const auto on_imu = [&](const formats::ImuSample& s) -> Status {
    std::optional<NavState> st = vio->AddImu(s);
    if (out && st) OMNI_RETURN_IF_ERROR(out->WriteOdometry(formats::kVioImuOdometryTopic, s.t_ns, st->T_world_imu, st->v_world, st->omega));
    return Status::Ok();
  };
  const auto on_frame_set = [&](const formats::FrameSet& fs) -> Status {
    OMNI_ASSIGN_OR_RETURN(std::optional<FrameUpdate> up, vio->AddFrameSet(fs));
    if (out) OMNI_RETURN_IF_ERROR(WriteTracks(out.get(), formats::kVioTracksTopic, *vio->last_tracked(), rig, vio->cameras()));
    if (!up) return Status::Ok();
    keyframes += up->keyframe;
    // On the IMU clock (the state's time: the stamp plus the rig's timeshift), as ground truth is.
    traj.push_back({up->state.t_ns, up->state.T_world_imu});
    if (out) {
      OMNI_RETURN_IF_ERROR(WriteFrameState(out.get(), up->state));
      if (up->keyframe) {  // The window as it goes on (the marginalized keyframe gone).
        std::vector<Eigen::Vector3f> pts;
        std::vector<float> cam;
        vio->estimator().Landmarks(&pts, &cam);
        OMNI_RETURN_IF_ERROR(out->WritePointCloud(formats::kVioLandmarksTopic, up->state.t_ns, pts, cam, "camera", "world"));
      }
    }
    if (o.progress) o.progress(fs.t_ns - t_first, t_last - t_first, fmt::format("{} kf, {} tracks", keyframes, up->tracked));
    return Status::Ok();
  };
  const auto emit = [&](const Item& it) { return it.imu ? on_imu(*it.imu) : on_frame_set(*it.frame); };
  formats::SkippedMessages skipped;
  formats::LogReader::Callbacks cb;
  cb.skipped = &skipped;
  cb.on_imu = [&](const formats::ImuSample& s) { return order.Imu(Item{s, nullptr}, s.t_ns, emit); };
  cb.on_frame_set = [&](const formats::FrameSet& fs) {
    if (order.PassesNow(fs.t_ns)) return on_frame_set(fs);  // No copy of its images to hold.
    return order.Frame(Item{std::nullopt, std::make_shared<const formats::FrameSet>(fs)}, fs.t_ns, emit);
  };
  OMNI_RETURN_IF_ERROR(reader->Read(cb, t_first + static_cast<int64_t>(o.start_s * 1e9)));
  OMNI_RETURN_IF_ERROR(order.Flush(emit));
  BatchVioSummary sum = vio->Summary(std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count());
  sum.skipped = skipped;
  if (sum.estimated == 0)
    return FailedPreconditionError(o.log_path + ": no frame could be estimated (" + std::to_string(sum.frames) + " frames; is there IMU data before them?)");
  if (!o.out_tum.empty()) OMNI_RETURN_IF_ERROR(formats::WriteTumTrajectory(o.out_tum, traj));
  const Rig calibrated = CalibratedRig(rig, sum);
  if (!o.out_camchain.empty()) OMNI_RETURN_IF_ERROR(SaveKalibrCamchain(calibrated, o.out_camchain));
  if (out) OMNI_RETURN_IF_ERROR(FinishResultsLog(out.get(), o, sum, calibrated));
  return sum;
}

}  // namespace omni::vio
