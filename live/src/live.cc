#include "omni/live/live.h"
#include "omni/core/data_files.h"

#include <filesystem>
#include <map>
#include <optional>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/formats/trajectory_io.h"
#include "omni/recorder/sources.h"
#include "omni/viewer/protocol.h"
#include "omni/viewer/rig_stream.h"
#include "stages.h"

namespace omni::live {
namespace {

// The run's figures as the results' metadata "omni_live".
std::map<std::string, std::string> LiveMetadata(const LiveOptions& o, const LiveSummary& sum) {
  return {{"source", o.capture ? std::string("capture (") + EnumToString(o.capture->cameras.source, recorder::kCameraSourceNames) + " cameras)" : o.replay_log},
          {"frame_sets", std::to_string(sum.frame_sets)},
          {"vio_frames", std::to_string(sum.vio_frames)},
          {"depth_frames", std::to_string(sum.depth_frames)},
          {"depth_dropped", std::to_string(sum.depth_dropped)},
          {"imu_gaps", std::to_string(sum.imu_gaps)},
          {"vio_latency_p99_ms", fmt::format("{:.1f}", sum.vio_latency.p99_ms)}};
}

std::string Fmt(const LatencyStats& l) { return l.count ? fmt::format("{:.1f}/{:.1f} ms", l.p50_ms, l.p99_ms) : std::string("-"); }

}  // namespace

Status LoadLiveConfig(const std::string& given, LiveOptions* o) {
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));  // hw/omninxt/live.yaml from any folder.
  LiveConfigFile f;
  OMNI_RETURN_IF_ERROR(LoadOptionsYaml(path, &f));
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  f.capture.ResolvePaths(dir.string());
  const auto resolve = [&](const std::string& p) { return ResolveRelativeTo(dir.string(), p); };
  if (!f.vio_config.empty()) OMNI_RETURN_IF_ERROR(LoadOptionsYaml(resolve(f.vio_config), &o->vio).WithContext(path + ": live.vio_config"));
  if (!f.depth_config.empty()) OMNI_RETURN_IF_ERROR(LoadOptionsYaml(resolve(f.depth_config), &o->depth_config).WithContext(path + ": live.depth_config"));
  OMNI_RETURN_IF_ERROR(f.capture.Validate().WithContext(path));
  o->capture = f.capture;
  o->depth = f.depth;
  o->mavlink = f.mavlink;
  o->odometry_rate_hz = f.odometry_rate_hz;
  o->imu_wait_ms = f.imu_wait_ms;
  o->map_interval_s = f.map_interval_s;
  return Status::Ok();
}

Status LiveOptions::Validate() const {
  if (!capture && replay_log.empty()) return InvalidArgumentError("live: no source (--config live.yaml or --replay LOG)");
  if (capture && !replay_log.empty()) return InvalidArgumentError("live: two sources: --config (capture) and --replay");
  if (capture && lockstep) return InvalidArgumentError("live: --lockstep replays a log; it has no meaning with capture");
  if (!capture && !record_out.empty())
    return InvalidArgumentError("live: --record needs capture (a replayed log is recorded already; --out-log writes the results)");
  if (duration_s < 0 || imu_wait_ms < 0) return InvalidArgumentError("live: duration_s and imu_wait_ms must be >= 0");
  if (capture) OMNI_RETURN_IF_ERROR(capture->Validate());
  if (!(rate > 0) || rate > 100) return InvalidArgumentError(fmt::format("live: --rate {} (0 to 100)", rate));
  if (odometry_rate_hz < 0) return InvalidArgumentError("live: odometry_rate_hz must be >= 0");
  if (map_interval_s < 0) return InvalidArgumentError("live: map_interval_s must be >= 0");
  if (max_vio_queue_frames < 2) return InvalidArgumentError("live: max_vio_queue_frames must be >= 2");
  if (!depth && (!out_cloud.empty() || !out_octomap.empty() || map_interval_s > 0))
    return InvalidArgumentError("live: the map outputs need depth (no --no-depth)");
  if (status_interval_s <= 0) return InvalidArgumentError("live: status_interval_s must be > 0");
  OMNI_RETURN_IF_ERROR(vio.Validate());
  if (depth) OMNI_RETURN_IF_ERROR(depth_config.Validate());
  return Status::Ok();
}

std::string LiveStatus::ToLine() const {
  return fmt::format(
             "[{:6.1f} s] vio {:.1f} Hz {} (p50/p99; track {}, window {}) queue {} | depth {:.1f} Hz {} dropped {} | odometry {:.0f} Hz | cpu {:.0f}% rss "
             "{:.0f} MB",
             elapsed_s, vio_hz, Fmt(vio_latency), Fmt(track_latency), Fmt(window_latency), vio_queue, depth_hz, Fmt(depth_latency), depth_dropped, odometry_hz,
             cpu_percent, rss_mb) +
         (capture.empty() ? std::string() : " || " + capture) + [&] {
           std::string w;
           for (const std::string& x : warnings) w += " | " + x;
           return w;
         }();
}

std::string LiveSummary::ToText() const {
  std::string s = fmt::format("live: {:.1f} s of log in {:.1f} s\n", log_span_s, wall_s);
  s += fmt::format("  vio: {} of {} frame sets processed ({} dropped), {} estimated; latency p50 {:.1f} ms, p99 {:.1f} ms, max {:.1f} ms; queue peak {}\n",
                   vio_frames, frame_sets, vio_dropped, vio_estimated, vio_latency.p50_ms, vio_latency.p99_ms, vio_latency.max_ms, vio_queue_peak);
  s += fmt::format("  vio stages: tracking p50 {:.1f} ms, p99 {:.1f} ms; keyframe window (behind the pose) p50 {:.1f} ms, p99 {:.1f} ms, max {:.1f} ms\n",
                   track_latency.p50_ms, track_latency.p99_ms, window_latency.p50_ms, window_latency.p99_ms, window_latency.max_ms);
  s += fmt::format("  depth: {} frames ({:.1f} Hz), {} dropped while busy; latency p50 {:.1f} ms, p99 {:.1f} ms; world cloud {} points\n", depth_frames,
                   depth_hz, depth_dropped, depth_latency.p50_ms, depth_latency.p99_ms, cloud_points);
  if (octomap_leaves || map_updates)
    s += fmt::format("  map: {} snapshots while running; octomap {} leaves, {} occupied\n", map_updates, octomap_leaves, octomap_occupied);
  s += fmt::format("  odometry: {} ODOMETRY messages sent, {} send errors; {} TIMESYNC requests answered\n", odometry_sent, send_errors, timesync_replies);
  if (imu_gaps || frames_without_imu)
    s += fmt::format("  imu: {} gaps seen by VIO; {} frame sets estimated before the IMU reached them\n", imu_gaps, frames_without_imu);
  if (view_connections)
    s += fmt::format("  view: {} client connection(s); {} messages sent, {} dropped for slow clients; {} camera previews\n", view_connections, view_sent,
                     view_dropped, view_previews);
  s += vio.BriefReport();
  if (capture) s += "capture:\n" + capture->ToText();
  return s;
}

namespace {

using internal::DepthStage;
using internal::FailureLatch;
using internal::OdometrySink;
using internal::ReplaySource;
using internal::ResultsWriter;
using internal::SourceItem;
using internal::StatusReporter;
using internal::VioStage;
using internal::WarningBoard;

// The pipeline's stages, made and owned together (see stages.h for who talks to whom).
struct Stages {
  FailureLatch failure;
  WarningBoard warnings;
  std::unique_ptr<viewer::RigStream> view;  // --view; first in, last out: the stages write into it.
  std::unique_ptr<ResultsWriter> results;
  std::unique_ptr<OdometrySink> odometry;
  std::unique_ptr<DepthStage> depth;  // Null with --no-depth.
  std::unique_ptr<VioStage> vio;
  std::unique_ptr<StatusReporter> status;

  static Result<std::unique_ptr<Stages>> Create(const LiveOptions& o, const Rig& rig, int64_t t_first, const std::function<void(const LiveStatus&)>& on_status,
                                                std::function<int64_t()> data_now) {
    auto s = std::make_unique<Stages>();
    if (!o.view.empty()) {
      OMNI_ASSIGN_OR_RETURN(s->view, StartView(o, rig));
    }
    OMNI_ASSIGN_OR_RETURN(s->results, ResultsWriter::Create(o.out_log, o.record_out, rig, s->view.get()));
    OMNI_ASSIGN_OR_RETURN(s->odometry, OdometrySink::Open(o));
    if (o.depth) {
      OMNI_ASSIGN_OR_RETURN(s->depth, DepthStage::Create(rig, o, s->results.get(), &s->failure));
    }
    OMNI_ASSIGN_OR_RETURN(s->vio, VioStage::Create(rig, o, t_first, s->results.get(), s->odometry.get(), s->depth.get(), &s->warnings, &s->failure));
    // Each status also as /diagnostics: into the results and to the view.
    const auto status = [on_status, data_now, results = s->results.get(), view = s->view.get()](const LiveStatus& ls) {
      if (on_status) on_status(ls);
      const int64_t t = data_now();
      const formats::ros2::DiagnosticArray d = internal::LiveDiagnostics(ls, t);
      if (view) view->Diagnostics(t, d);
      (void)results->Write(512, [t, d](formats::LogWriter* w) { return w->WriteDiagnostics(t, d); });
    };
    s->status = std::make_unique<StatusReporter>(o, status, s->vio.get(), s->depth.get(), s->odometry.get(), &s->warnings, &s->failure);
    return s;
  }
  // The source's items to the view (never waits on it), then `push`.
  static std::function<Status(SourceItem)> Tap(viewer::RigStream* view, std::function<Status(SourceItem)> push) {
    if (!view) return push;
    return [view, push = std::move(push)](SourceItem it) {
      if (it.frame) view->FrameSet(it.frame);
      if (it.imu) view->Imu(*it.imu);
      return push(std::move(it));
    };
  }
  static Result<std::unique_ptr<viewer::RigStream>> StartView(const LiveOptions& o, const Rig& rig) {
    OMNI_ASSIGN_OR_RETURN(const auto addr, viewer::ParseViewAddress(o.view));
    viewer::StreamOptions so;
    so.server.address = addr.first;
    so.server.port = addr.second;
    so.server.name = "omni live";
    so.preview_hz = o.view_preview_hz;
    so.preview_width = o.view_preview_width;
    OMNI_ASSIGN_OR_RETURN(auto view, viewer::RigStream::Start(rig, so));
    LogInfo("view: {} (Foxglove: Open connection -> Foxglove WebSocket)", view->url());
    return view;
  }
  void CountView(LiveSummary* sum) const {
    if (!view) return;
    const viewer::StreamStats v = view->stats();
    sum->view_connections = static_cast<uint64_t>(v.server.connections);
    sum->view_sent = v.server.sent;
    sum->view_dropped = v.server.dropped_slow + v.server.dropped_outbox;
    sum->view_previews = v.previews;
  }
  // The stages' threads (none in lockstep: the source runs every stage itself).
  void Start(const LiveOptions& o, int64_t wall0) {
    if (!o.lockstep) {
      vio->Start();
      if (depth) depth->Start();
    }
    status->Start(wall0);
  }
  // The source ended: VIO, then depth, work off their queues. Idempotent.
  void Finish() {
    vio->Finish();
    if (depth) depth->Finish();
  }
  LiveSummary CountSoFar() {
    LiveSummary s;
    vio->Count(&s);
    if (depth) depth->Count(&s);
    return s;
  }
};

// The recorder's sources as the pipeline's: every set and IMU sample into VIO, the results into
// the recording (and the live summary, before it closes).
Result<recorder::RecordSummary> RunCapture(const LiveOptions& o, const Rig& rig, recorder::RecordSources sources, Stages* st) {
  recorder::RecordRun run;
  run.out = o.record_out;
  run.duration_s = o.duration_s;
  run.stop = st->status->stop_capture();
  run.on_status = [st](const recorder::RecordStatus& s) { st->status->SetCapture(s); };
  const auto to_vio = Stages::Tap(st->view.get(), [st](SourceItem it) { return st->vio->Push(std::move(it)); });
  const auto push = [st, to_vio](SourceItem it) {
    it.available_ns = recorder::HostNowNs();
    if (!to_vio(std::move(it)).ok()) st->status->StopCapture();
  };
  run.on_frame_set = [push](std::shared_ptr<const formats::FrameSet> fs) {
    SourceItem it;
    it.frame = std::move(fs);
    push(std::move(it));
  };
  run.on_imu = [push](const formats::ImuSample& m) {
    SourceItem it;
    it.imu = m;
    push(std::move(it));
  };
  run.on_writer = [st](recorder::RecordWriter* w) { st->results->SetRecording(w); };
  run.before_close = [st, &o] {  // The last results and the live summary go into the recording before it closes.
    st->Finish();
    if (recorder::RecordWriter* w = st->results->recording()) {
      w->PushResult(0, [md = LiveMetadata(o, st->CountSoFar())](formats::LogWriter* lw) { return lw->WriteMetadata("omni_live", md); });
    }
  };
  Result<recorder::RecordSummary> rec = recorder::Record(*o.capture, rig, std::move(sources), run);
  st->results->SetRecording(nullptr);
  return rec;
}

}  // namespace

Result<LiveSummary> RunLive(const LiveOptions& o, const std::function<void(const LiveStatus&)>& on_status) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_RETURN_IF_ERROR(CheckOutputPaths({o.out_tum, o.out_cloud, o.out_octomap, o.out_log, o.record_out}));  // Before the flight, not after it.
  // The source.
  std::unique_ptr<formats::LogReader> reader;
  Rig rig;
  std::optional<recorder::RecordSources> sources;
  int64_t t_first = 0;  // The data's time origin.
  if (o.capture) {
    OMNI_ASSIGN_OR_RETURN(rig, recorder::LoadRecordRig(*o.capture));
    OMNI_ASSIGN_OR_RETURN(sources, recorder::OpenRecordSources(*o.capture));
    t_first = recorder::HostNowNs();
  } else {
    OMNI_ASSIGN_OR_RETURN(reader, formats::LogReader::Open(o.replay_log));
    OMNI_RETURN_IF_ERROR(formats::CheckLogIntact(*reader, o.replay_log, o.allow_damaged));
    if (!reader->rig().ok()) return reader->rig().status().WithContext(o.replay_log);
    rig = *reader->rig();
    OMNI_RETURN_IF_ERROR(CheckRigExtrinsics(rig, o.replay_log + " (its rig)", /*strict=*/false));
    if (const auto& st = reader->mcap().statistics()) t_first = static_cast<int64_t>(st->message_start_time);
  }
  std::optional<ReplaySource> replay;
  if (reader) replay.emplace(reader.get(), o, t_first);
  // The data's clock (the ODOMETRY and diagnostics stamps): the host's with capture, else the replay's.
  int64_t wall0 = 0;
  const std::function<int64_t()> data_now = [&replay, &wall0]() -> int64_t { return replay ? replay->DataNow(wall0) : recorder::HostNowNs(); };
  // The stages, running.
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<Stages> st, Stages::Create(o, rig, t_first, on_status, data_now));
  wall0 = recorder::HostNowNs();
  st->odometry->StartTimesync(data_now);  // TIMESYNC answers on the data's clock.
  st->Start(o, wall0);
  // The source until it ends (or the stop).
  LiveSummary sum;
  Status read = Status::Ok();
  if (o.capture) {
    Result<recorder::RecordSummary> rec = RunCapture(o, rig, std::move(*sources), st.get());
    if (rec.ok())
      sum.capture = *rec;
    else
      st->failure.Set(rec.status(), "capture");
  } else {
    read = replay->Run(wall0, Stages::Tap(st->view.get(), [&](SourceItem it) { return st->vio->Push(std::move(it)); }));
    if (read.ok() && o.lockstep) read = st->vio->FlushLockstep();
  }
  if (read.code() == StatusCode::kCancelled) read = Status::Ok();  // Ctrl-C: finish what is queued.
  st->failure.Set(read, "");
  st->Finish();
  st->status->Stop();
  if (st->failure.failed()) return st->failure.status();
  // The summary and the files.
  OMNI_RETURN_IF_ERROR(st->vio->Close(wall0, &sum));
  sum.odometry_sent = st->odometry->sent();
  sum.send_errors = st->odometry->errors();
  sum.timesync_replies = st->odometry->StopTimesync();
  if (st->depth) OMNI_RETURN_IF_ERROR(st->depth->Close(sum.wall_s, &sum));
  if (!o.out_tum.empty()) OMNI_RETURN_IF_ERROR(formats::WriteTumTrajectory(o.out_tum, st->vio->trajectory()));
  OMNI_RETURN_IF_ERROR(st->results->Close(LiveMetadata(o, sum)));
  st->CountView(&sum);
  return sum;
}

}  // namespace omni::live
