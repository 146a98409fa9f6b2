#include "omni/vio/batch_vio.h"

#include <chrono>

#include <fmt/format.h>

#include "omni/core/logging.h"
#include "omni/formats/trajectory_io.h"

namespace omni::vio {

Status VioConfig::Validate() const {
  OMNI_RETURN_IF_ERROR(frontend.Validate());
  return estimator.Validate();
}

std::string BatchVioSummary::BriefReport() const {
  std::string s = fmt::format("frames: {} ({} keyframes, {} with an estimate)\n", frames, keyframes, estimated);
  s += "tracks per frame:";
  for (size_t k = 0; k < cameras.size(); ++k) s += fmt::format(" cam{} {:.1f}", cameras[k], mean_tracks[k]);
  s += fmt::format("\nfront end {:.2f} ms/frame; preintegration {:.3f} ms/frame; solver {:.2f} ms/keyframe, {:.1f} iterations\n", frontend_ms,
                   preintegration_ms, solve_ms, mean_iterations);
  s += fmt::format("initialized {}; failures (re-initialized): {}\n", started_moving ? "in motion" : "at rest", failures);
  for (const auto& m : failure_messages) s += "  " + m + "\n";
  if (imu_gaps || frame_gaps) s += fmt::format("gaps: {} in the IMU, {} in the images\n", imu_gaps, frame_gaps);
  s += fmt::format("{:.1f} s of log in {:.1f} s: {:.1f}x real time\n", log_span_s, wall_s, wall_s > 0 ? log_span_s / wall_s : 0.0);
  return s;
}

Result<BatchVioSummary> RunBatchVio(const BatchVioOptions& o) {
  OMNI_RETURN_IF_ERROR(o.config.Validate());
  if (o.out_tum.empty() && o.out_log.empty()) return InvalidArgumentError("nothing to write: give --out and/or --out-log");
  OMNI_ASSIGN_OR_RETURN(auto reader, formats::LogReader::Open(o.log_path));
  if (!reader->rig().ok()) return reader->rig().status();
  const Rig& rig = *reader->rig();
  std::vector<int> cams = o.cameras;
  if (cams.empty()) {
    for (int i = 0; i < rig.num_cameras(); ++i) cams.push_back(i);
  }
  OMNI_ASSIGN_OR_RETURN(auto frontend, Frontend::Create(rig, cams, o.config.frontend));
  OMNI_ASSIGN_OR_RETURN(auto estimator, Estimator::Create(rig, cams, frontend->focal_px(), o.config.estimator));
  std::unique_ptr<formats::LogWriter> out;
  if (!o.out_log.empty()) {
    OMNI_ASSIGN_OR_RETURN(out, formats::LogWriter::Create(o.out_log, rig));
  }

  BatchVioSummary sum;
  sum.cameras = cams;
  sum.mean_tracks.assign(cams.size(), 0.0);
  std::vector<formats::StampedPose> traj;
  int64_t t_first = 0, t_last = 0;
  if (const auto& st = reader->mcap().statistics()) t_first = static_cast<int64_t>(st->message_start_time), t_last = static_cast<int64_t>(st->message_end_time);
  int64_t last_imu = -1, last_frame = -1, first_frame = -1;
  double fe_ms = 0, solve_ms = 0, iters = 0, pre_ms = 0;
  const auto wall0 = std::chrono::steady_clock::now();
  formats::LogReader::Callbacks cb;
  cb.on_imu = [&](const formats::ImuSample& s) -> Status {
    if (last_imu >= 0 && s.t_ns <= last_imu) return Status::Ok();  // Out of order or duplicate: skipped.
    if (last_imu >= 0 && rig.imu && rig.imu->update_rate_hz > 0 && (s.t_ns - last_imu) * 1e-9 > 3.0 / rig.imu->update_rate_hz) ++sum.imu_gaps;
    last_imu = s.t_ns;
    estimator->AddImu(s);
    if (out && estimator->initialized()) {
      if (auto st = estimator->Propagate(s.t_ns)) OMNI_RETURN_IF_ERROR(out->WriteOdometry("/vio/odometry_imu", s.t_ns, st->T_world_imu, st->v_world, st->omega));
    }
    return Status::Ok();
  };
  cb.on_frame_set = [&](const formats::FrameSet& fs) -> Status {
    ++sum.frames;
    if (last_frame >= 0 && (fs.t_ns - last_frame) > 75'000'000) ++sum.frame_gaps;  // > 1.5 periods at 20 Hz.
    last_frame = fs.t_ns;
    if (first_frame < 0) first_frame = fs.t_ns;
    OMNI_ASSIGN_OR_RETURN(FrontendFrame ff, frontend->Process(fs));
    fe_ms += ff.ms;
    for (size_t k = 0; k < ff.cameras.size(); ++k) sum.mean_tracks[k] += static_cast<double>(ff.cameras[k].size());
    double kf_stage_ms = 0;
    const auto complete = [&](FrontendFrame* f) -> Status {
      const double before = f->ms;
      OMNI_RETURN_IF_ERROR(frontend->CompleteKeyframe(f));
      kf_stage_ms = f->ms - before;
      return Status::Ok();
    };
    OMNI_ASSIGN_OR_RETURN(std::optional<FrameUpdate> up, estimator->AddFrame(std::move(ff), complete));
    fe_ms += kf_stage_ms;
    if (!up) return Status::Ok();
    ++sum.estimated;
    pre_ms += up->preintegration_ms;
    if (up->keyframe) ++sum.keyframes, solve_ms += up->solve_ms, iters += up->iterations;
    if (up->reinitialized) {
      ++sum.failures;
      const std::string m = fmt::format("t = {:.2f} s: {}", (fs.t_ns - t_first) * 1e-9, up->failure);
      LogWarning("vio: {}; re-initialized", m);
      if (sum.failure_messages.size() < 5) sum.failure_messages.push_back(m);
    }
    traj.push_back({fs.t_ns, up->state.T_world_imu});
    if (out) {
      OMNI_RETURN_IF_ERROR(out->WriteOdometry("/vio/odometry", fs.t_ns, up->state.T_world_imu, up->state.v_world, up->state.omega));
      if (up->keyframe) {
        std::vector<Eigen::Vector3f> pts;
        std::vector<float> cam;
        estimator->Landmarks(&pts, &cam);
        OMNI_RETURN_IF_ERROR(out->WritePointCloud("/vio/landmarks", fs.t_ns, pts, cam, "camera", "world"));
      }
    }
    if (o.progress) o.progress(fs.t_ns - t_first, t_last - t_first, fmt::format("{} kf, {} tracks", sum.keyframes, up->tracked));
    return Status::Ok();
  };
  if (o.start_s < 0) return InvalidArgumentError("--start must be >= 0");
  OMNI_RETURN_IF_ERROR(reader->Read(cb, t_first + static_cast<int64_t>(o.start_s * 1e9)));
  sum.started_moving = !estimator->still_start();
  if (sum.estimated == 0) return FailedPreconditionError(o.log_path + ": no frame could be estimated (" + std::to_string(sum.frames) + " frames; is there IMU data before them?)");
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  sum.log_span_s = (last_frame - first_frame) * 1e-9;  // The images' span (IMU may cover more).
  for (double& m : sum.mean_tracks) m /= sum.frames;
  sum.frontend_ms = fe_ms / sum.frames;
  sum.preintegration_ms = pre_ms / sum.estimated;
  if (sum.keyframes) sum.solve_ms = solve_ms / sum.keyframes, sum.mean_iterations = iters / sum.keyframes;
  if (!o.out_tum.empty()) OMNI_RETURN_IF_ERROR(formats::WriteTumTrajectory(o.out_tum, traj));
  if (out) {
    OMNI_RETURN_IF_ERROR(out->WriteMetadata("omni_vio", {{"source", o.log_path}, {"keyframes", std::to_string(sum.keyframes)}}));
    OMNI_RETURN_IF_ERROR(out->Close());
  }
  return sum;
}

}  // namespace omni::vio
