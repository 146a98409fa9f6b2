#include "omni/recorder/recorder.h"
#include "omni/core/data_files.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/formats/scene_messages.h"
#include "omni/recorder/frame_sets.h"
#include "omni/recorder/imu_link.h"
#include "omni/recorder/record_writer.h"

namespace omni::recorder {
namespace {

namespace fs = std::filesystem;

std::string Join(const std::vector<uint64_t>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + std::to_string(v[i]);
  return s;
}

}  // namespace

Status RecordOptions::Imu::Validate() const {
  if (timesync_hz < 0 || timesync_hz > 100) return InvalidArgumentError(fmt::format("imu.timesync_hz: {} (0 to 100)", timesync_hz));
  if (!(rate_hz > 0)) return InvalidArgumentError("imu.rate_hz must be > 0");
  return Status::Ok();
}

Status RecordOptions::Validate() const {
  using C = CameraSourceKind;
  using T = TriggerSourceKind;
  const bool replay_cameras = cameras.source == C::kReplay;
  if (camchain.empty() && !replay_cameras) return InvalidArgumentError("camchain: no rig calibration given");
  if ((trigger.source == T::kReplay) != replay_cameras) {
    return InvalidArgumentError("cameras.source and trigger.source: replay cameras come with the replay trigger (both or neither)");
  }
  if (trigger.source == T::kSerial && (imu.port.empty() || imu.protocol != LinkProtocol::kOmnikit)) {
    return InvalidArgumentError("trigger.source serial: the MCU's trigger packets need imu.port with imu.protocol omnikit");
  }
  if (imu.source == ImuSourceKind::kReplay && !replay_cameras) return InvalidArgumentError("imu.source replay: the replayed IMU comes with the replay cameras");
  OMNI_RETURN_IF_ERROR(imu.Validate());
  AssemblerOptions timing = sets;  // The camera count is the source's; checked against it by Record.
  if (!timing.latency_ms.empty()) timing.num_cameras = static_cast<int>(timing.latency_ms.size());
  OMNI_RETURN_IF_ERROR(timing.Validate());
  OMNI_RETURN_IF_ERROR(writer.Validate());
  if (status_interval_s <= 0) return InvalidArgumentError("status_interval_s must be > 0");
  if (replay_cameras) {
    if (replay.log.empty()) return InvalidArgumentError("replay.log: the replay cameras need a log");
    OMNI_RETURN_IF_ERROR(ReplayOptions().Validate());
  } else {
    OMNI_RETURN_IF_ERROR(cameras.v4l2.Validate());
    if (trigger.source != T::kSerial) OMNI_RETURN_IF_ERROR(GpioOptions().Validate());
  }
  return Status::Ok();
}

ReplayRigOptions RecordOptions::ReplayOptions() const {
  ReplayRigOptions r = replay;
  r.rate_hz = trigger.gpio.rate_hz;
  r.latency_ms = sets.latency_ms;
  return r;
}

GpioTriggerOptions RecordOptions::GpioOptions() const {
  GpioTriggerOptions g = trigger.gpio;
  g.mode = trigger.source == TriggerSourceKind::kGpioOut ? GpioTriggerOptions::Mode::kOutput : GpioTriggerOptions::Mode::kInput;
  return g;
}

void RecordOptions::ResolvePaths(const std::string& dir) {
  // Paths written in the file are relative to it; the defaults name the shipped rig (hw/...),
  // resolved from the executable's data folder when the rig is loaded (LoadRig).
  const RecordOptions defaults;
  if (camchain != defaults.camchain) camchain = ResolveRelativeTo(dir, camchain);
  if (imu_calibration != defaults.imu_calibration) imu_calibration = ResolveRelativeTo(dir, imu_calibration);
  replay.log = ResolveRelativeTo(dir, replay.log);
}

Result<RecordOptions> LoadRecordOptions(const std::string& given) {
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));  // hw/omninxt/record.yaml from any folder.
  RecordOptions o;
  // Validation after the paths are resolved (LoadOptionsYaml validates the raw ones too: cheap).
  OMNI_RETURN_IF_ERROR(LoadOptionsYaml(path, &o));
  o.ResolvePaths(fs::path(path).parent_path().string());
  return o;
}

Result<Rig> LoadRecordRig(const RecordOptions& o) {
  if (!o.camchain.empty()) {
    // Defaults name the shipped rig (hw/...), which LoadRig finds from the executable.
    Result<Rig> r = LoadRig(o.camchain, o.imu_calibration);
    if (!r.ok()) return r.status().WithContext("rig");
    OMNI_RETURN_IF_ERROR(CheckRigExtrinsics(*r, o.camchain, /*strict=*/false));
    return r;
  }
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(o.replay.log));
  if (!reader->rig().ok()) return reader->rig().status().WithContext(o.replay.log);
  return *reader->rig();
}

Result<RecordSources> OpenRecordSources(const RecordOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  RecordSources s;
  if (o.cameras.source == CameraSourceKind::kReplay) {
    OMNI_ASSIGN_OR_RETURN(s.replay, ReplayRig::Open(o.ReplayOptions()));
    s.cameras = s.replay->Cameras();
    s.trigger = s.replay->Trigger();
    if (o.imu.source == ImuSourceKind::kReplay) s.imu = s.replay->Imu();
  } else {
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<V4L2Cameras> cams, V4L2Cameras::Open(o.cameras.v4l2));
    s.cameras = std::move(cams);
    if (o.trigger.source != TriggerSourceKind::kSerial) {
      OMNI_ASSIGN_OR_RETURN(std::unique_ptr<GpioTrigger> t, GpioTrigger::Open(o.GpioOptions()));
      s.trigger = std::move(t);
    }
  }
  if (o.imu.source == ImuSourceKind::kSerial && !o.imu.port.empty()) {
    OMNI_ASSIGN_OR_RETURN(SerialPort port, SerialPort::Open(o.imu.port, o.imu.baud));
    s.imu_port = std::make_unique<SerialPort>(std::move(port));
  }
  return s;
}

std::string RecordStatus::Figures() const {
  std::string fps_s;
  for (size_t i = 0; i < fps.size(); ++i) fps_s += fmt::format("{}{:.1f}", i ? " " : "", fps[i]);
  return fmt::format("fps {} | imu {:.0f} Hz | lost frames {} sets flagged {} writer drops {} imu lost {} | queue {:.1f} MB | {:.1f} MB/s | disk {}", fps_s,
                     imu_hz, lost_frames, flagged_sets, writer_drops, imu_lost, queue_bytes / 1e6, write_mb_s,
                     disk_free_gb >= 0 ? fmt::format("{:.1f} GB free", disk_free_gb) : "?");
}

formats::ros2::DiagnosticArray RecordStatus::ToDiagnostics(int64_t t_ns) const {
  std::vector<formats::ros2::KeyValue> v = {{"elapsed_s", fmt::format("{:.1f}", elapsed_s)}};
  for (size_t i = 0; i < fps.size(); ++i) v.push_back({fmt::format("cam{}_fps", i), fmt::format("{:.1f}", fps[i])});
  v.insert(v.end(), {
                        {"imu_hz", fmt::format("{:.0f}", imu_hz)},
                        {"lost_frames", std::to_string(lost_frames)},
                        {"flagged_sets", std::to_string(flagged_sets)},
                        {"writer_drops", std::to_string(writer_drops)},
                        {"imu_lost", std::to_string(imu_lost)},
                        {"queue_mb", fmt::format("{:.1f}", queue_bytes / 1e6)},
                        {"write_mb_s", fmt::format("{:.1f}", write_mb_s)},
                        {"disk_free_gb", disk_free_gb >= 0 ? fmt::format("{:.1f}", disk_free_gb) : "?"},
                    });
  return formats::Diagnostics(t_ns, "omni record", warnings, std::move(v));
}

std::string RecordStatus::ToLine() const {
  std::string line = fmt::format("[{:6.1f} s] ", elapsed_s) + Figures();
  for (const std::string& w : warnings) line += " | " + w;
  return line;
}

std::map<std::string, std::string> RecordSummary::ToMetadata() const {
  std::map<std::string, std::string> m;
  m["duration_s"] = fmt::format("{:.3f}", duration_s);
  m["trigger_edges"] = std::to_string(trigger_edges);
  m["missed_triggers"] = std::to_string(missed_triggers);
  m["sets"] = std::to_string(sets);
  m["sets_complete"] = std::to_string(complete);
  m["sets_incomplete"] = std::to_string(incomplete);
  m["sets_ambiguous"] = std::to_string(ambiguous);
  m["sets_written"] = std::to_string(sets_written);
  m["sets_dropped"] = std::to_string(sets_dropped);
  m["orphan_frames"] = std::to_string(orphan_frames);
  m["frames"] = Join(frames);
  m["frames_dropped"] = Join(frames_dropped);
  m["error_frames"] = Join(error_frames);
  m["imu_samples"] = std::to_string(imu_samples);
  m["imu_written"] = std::to_string(imu_written);
  m["imu_dropped"] = std::to_string(imu_dropped);
  m["imu_lost"] = std::to_string(imu_lost);
  m["imu_link_frames_lost"] = std::to_string(imu_link_frames_lost);
  m["imu_crc_errors"] = std::to_string(imu_crc_errors);
  m["imu_bytes_skipped"] = std::to_string(imu_bytes_skipped);
  m["imu_rate_hz"] = fmt::format("{:.2f}", imu_rate_hz);
  m["clock_drift_ppm"] = fmt::format("{:.2f}", clock_drift_ppm);
  std::string fl;
  for (const std::string& f : flagged) fl += f + "\n";
  m["flagged_sets"] = fl;
  m["stopped"] = stopped;
  return m;
}

std::string RecordSummary::ToText() const {
  std::string s =
      fmt::format("recorded {:.1f} s into {}\n", duration_s,
                  files.empty() ? std::string("(nothing)") : files.front() + (files.size() > 1 ? fmt::format(" (+{} splits)", files.size() - 1) : ""));
  s += fmt::format("  trigger edges {} (missed {}); frame sets {}: {} complete, {} incomplete, {} ambiguous\n", trigger_edges, missed_triggers, sets, complete,
                   incomplete, ambiguous);
  s += fmt::format("  written {} sets, dropped by the writer {}; orphan frames {}\n", sets_written, sets_dropped, orphan_frames);
  s += fmt::format("  frames per camera {}; dropped (sequence gaps) {}; driver error frames {}\n", Join(frames), Join(frames_dropped), Join(error_frames));
  if (!imu_configured) {
    s += "  imu: none configured\n";
  } else {
    s += fmt::format(
        "  imu {} samples ({:.1f} Hz), written {}, dropped {}, lost {} (link frames lost {}), bad packets {} ({} bytes skipped), clock drift {:.1f} ppm\n",
        imu_samples, imu_rate_hz, imu_written, imu_dropped, imu_lost, imu_link_frames_lost, imu_crc_errors, imu_bytes_skipped, clock_drift_ppm);
  }
  for (size_t i = 0; i < flagged.size() && i < 10; ++i) s += "  flagged: " + flagged[i] + "\n";
  if (flagged.size() > 10) s += fmt::format("  ... {} more flagged sets (metadata omni_record.flagged_sets)\n", flagged.size() - 10);
  if (!stopped.empty()) s += "  STOPPED EARLY: " + stopped + "\n";
  return s;
}

namespace {

// One recording, in stages: Setup (the assembler, the writer), StartCapture (the sources and a
// capture thread each: cameras, trigger, the IMU link or the decoded IMU), Run (the main loop:
// sets written as their cameras arrive or their wait ends, the status once a second, until the
// duration, the stop or a failure), StopCapture (threads joined, the last sets written, the
// caller's before_close), Finish (the summary and the last file closed with it as metadata).
class Recording {
 public:
  Recording(const RecordOptions& o, const Rig& rig, RecordSources src, const RecordRun& run)
      : o_(o), rig_(rig), src_(std::move(src)), run_(run), n_(src_.cameras ? src_.cameras->num_cameras() : 0) {}
  ~Recording() { JoinCapture(); }
  Status Setup();
  Status StartCapture();
  void Run();
  void StopCapture();
  Result<RecordSummary> Finish();

 private:
  void CameraLoop();
  void TriggerLoop();
  void SerialImuLoop();
  void DecodedImuLoop();
  void Fail(const Status& s);
  void AddEdges(const std::vector<TriggerEdge>& edges);   // Under mu_.
  bool BelongsToIgnoredEdge(const CameraFrame& f) const;  // Under mu_.
  void WriteSets(std::vector<AssembledSet> sets);
  bool Step(int64_t now);                                                        // One pass of the main loop; true when the recording is done.
  RecordStatus MakeStatus(int64_t now, double dt, const RecordWriterStats& ws);  // dt: since the last status, s.
  void JoinCapture();
  std::map<std::string, std::string> Metadata(const RecordSummary& s) const;

  const RecordOptions& o_;
  const Rig& rig_;
  RecordSources src_;
  const RecordRun& run_;
  const int n_;
  std::vector<int64_t> latency_ns_;
  int64_t match_window_ns_ = 0, max_wait_ns_ = 0, max_latency_ns_ = 0;
  std::unique_ptr<RecordWriter> writer_;  // Null: nothing recorded (a live pipeline that only consumes).
  std::vector<std::thread> threads_;
  std::atomic<bool> stop_capture_{false};
  // Once the recording ends, edges after this are ignored and the frames of the edges before it
  // get their max wait to arrive (the last sets are not cut short).
  std::atomic<int64_t> closing_ns_{INT64_MAX};
  int64_t t0_ = 0, t_end_ = 0;
  // Under mu_: the assembler, the images, the capture threads' counters and the first failure.
  std::mutex mu_;
  std::unique_ptr<FrameSetAssembler> assembler_;
  std::map<uint64_t, CameraFrame> images_;
  uint64_t next_handle_ = 0, edges_ = 0;
  std::vector<int64_t> last_frame_ns_;
  int64_t last_imu_ns_ = 0;
  std::vector<int64_t> ignored_edges_;  // After closing_ns_; their frames are not orphans.
  ImuLinkStats link_stats_;
  double drift_ppm_ = 0;
  Status fatal_ = Status::Ok();
  // The main loop's.
  RecordSummary summary_;
  std::string stopped_;
  int64_t next_status_ = 0, last_status_ns_ = 0;
  std::vector<uint64_t> frames_at_status_;
  uint64_t imu_at_status_ = 0, bytes_at_status_ = 0, crc_at_status_ = 0;
  std::vector<bool> cam_silent_;
  bool imu_silent_ = false;
};

Status Recording::Setup() {
  if (!src_.cameras) return InvalidArgumentError("record: no camera source");
  if (n_ != rig_.num_cameras()) {
    return InvalidArgumentError(fmt::format("record: {} cameras in the source, {} in the rig ({})", n_, rig_.num_cameras(), o_.camchain));
  }
  AssemblerOptions ao = o_.sets;
  ao.num_cameras = n_;
  OMNI_ASSIGN_OR_RETURN(assembler_, FrameSetAssembler::Create(ao));
  latency_ns_ = ao.LatenciesNs();
  match_window_ns_ = ao.match_window_ns(), max_wait_ns_ = ao.max_wait_ns();
  for (int64_t l : latency_ns_) max_latency_ns_ = std::max(max_latency_ns_, l);
  if (!run_.out.empty()) {
    RecordWriterOptions wo = o_.writer;
    wo.path = run_.out;
    wo.log.mcap.compression_level = wo.log.mcap.compression == formats::Compression::kZstd ? 1 : 0;  // Fast enough to keep up.
    OMNI_ASSIGN_OR_RETURN(writer_, RecordWriter::Start(rig_, wo));
  }
  if (run_.on_writer) run_.on_writer(writer_.get());
  last_frame_ns_.assign(n_, 0);
  frames_at_status_.assign(n_, 0);
  cam_silent_.assign(n_, false);
  return Status::Ok();
}

Status Recording::StartCapture() {
  OMNI_RETURN_IF_ERROR(src_.cameras->Start());
  if (src_.trigger) OMNI_RETURN_IF_ERROR(src_.trigger->Start());
  if (src_.imu) OMNI_RETURN_IF_ERROR(src_.imu->Start());
  t0_ = HostNowNs();
  next_status_ = t0_ + static_cast<int64_t>(o_.status_interval_s * 1e9);
  last_status_ns_ = t0_;
  threads_.emplace_back([this] { CameraLoop(); });
  if (src_.trigger) threads_.emplace_back([this] { TriggerLoop(); });
  if (src_.imu_port) threads_.emplace_back([this] { SerialImuLoop(); });
  if (src_.imu) threads_.emplace_back([this] { DecodedImuLoop(); });
  return Status::Ok();
}

void Recording::Fail(const Status& s) {
  std::lock_guard<std::mutex> l(mu_);
  if (fatal_.ok()) fatal_ = s;
}

bool Recording::BelongsToIgnoredEdge(const CameraFrame& f) const {
  const int64_t latency = f.camera >= 0 && f.camera < n_ ? latency_ns_[f.camera] : 0;  // The assembler counts a bad index.
  for (int64_t e : ignored_edges_) {
    if (std::llabs(f.stamp_ns - e - latency) <= match_window_ns_) return true;
  }
  return f.stamp_ns - latency > closing_ns_ + match_window_ns_;  // Its edge is not reported yet.
}

void Recording::AddEdges(const std::vector<TriggerEdge>& edges) {
  for (const TriggerEdge& t : edges) {
    if (t.stamp_ns > closing_ns_) {
      ignored_edges_.push_back(t.stamp_ns);
      continue;
    }
    assembler_->AddTrigger(t.stamp_ns, t.count);
    ++edges_;
  }
}

void Recording::CameraLoop() {
  std::vector<CameraFrame> frames;
  while (!stop_capture_) {
    frames.clear();
    if (Status s = src_.cameras->Wait(20, &frames); !s.ok()) return Fail(s.WithContext("cameras"));
    std::lock_guard<std::mutex> l(mu_);
    for (CameraFrame& f : frames) {
      if (closing_ns_ != INT64_MAX && BelongsToIgnoredEdge(f)) continue;
      const uint64_t h = next_handle_++;
      assembler_->AddFrame({f.camera, f.stamp_ns, f.sequence, h});
      last_frame_ns_[f.camera] = HostNowNs();
      images_.emplace(h, std::move(f));
    }
  }
}

void Recording::TriggerLoop() {
  std::vector<TriggerEdge> e;
  while (!stop_capture_) {
    e.clear();
    if (Status s = src_.trigger->Wait(20, &e); !s.ok()) return Fail(s.WithContext("trigger"));
    std::lock_guard<std::mutex> l(mu_);
    AddEdges(e);
  }
}

void Recording::SerialImuLoop() {
  ImuLink link(o_.imu.protocol, 30.0, o_.imu.rate_hz);
  std::vector<uint8_t> buf(4096);
  std::vector<LinkImuSample> samples;
  std::vector<TriggerEdge> mcu_edges;
  const bool mavlink = o_.imu.protocol == LinkProtocol::kMavlink;
  const int64_t sync_period = o_.imu.timesync_hz > 0 ? static_cast<int64_t>(1e9 / o_.imu.timesync_hz) : 0;
  int64_t next_sync = HostNowNs();
  uint8_t seq = 0;
  while (!stop_capture_) {
    if (mavlink && sync_period > 0 && HostNowNs() >= next_sync) {
      const std::vector<uint8_t> req = link.TimesyncRequest(HostNowNs(), seq++);
      if (Status w = src_.imu_port->Write(req.data(), req.size()); !w.ok()) return Fail(w.WithContext("imu"));
      next_sync += sync_period;
    }
    Result<size_t> got = src_.imu_port->Read(buf.data(), buf.size(), 10);
    if (!got.ok()) return Fail(got.status().WithContext("imu"));
    if (*got == 0) continue;
    const int64_t recv = HostNowNs();
    samples.clear();
    mcu_edges.clear();
    link.Feed(buf.data(), *got, recv, &samples, &mcu_edges);
    for (const LinkImuSample& s : samples) {
      formats::ImuSample m;
      m.t_ns = s.host_ns;
      m.gyro = s.gyro;
      m.accel = s.accel;
      if (writer_) writer_->Push(m, s.device_ns);
      if (run_.on_imu) run_.on_imu(m);
    }
    std::lock_guard<std::mutex> l(mu_);
    if (!samples.empty()) last_imu_ns_ = recv;
    AddEdges(mcu_edges);
    link_stats_ = link.stats();
    drift_ppm_ = link.drift_ppm();
  }
}

void Recording::DecodedImuLoop() {  // Samples on the host clock already (the replay's IMU).
  std::vector<formats::ImuSample> samples;
  const int64_t period = static_cast<int64_t>(1e9 / o_.imu.rate_hz);
  int64_t last = -1;
  while (!stop_capture_) {
    samples.clear();
    if (Status s = src_.imu->Wait(20, &samples); !s.ok()) return Fail(s.WithContext("imu"));
    uint64_t lost = 0;
    for (const formats::ImuSample& m : samples) {
      if (last >= 0) lost += SamplesMissing(m.t_ns - last, period);  // As ImuLink counts them.
      last = m.t_ns;
      if (writer_) writer_->Push(m);
      if (run_.on_imu) run_.on_imu(m);
    }
    std::lock_guard<std::mutex> l(mu_);
    if (!samples.empty()) last_imu_ns_ = HostNowNs();
    link_stats_.samples += samples.size();
    link_stats_.lost += lost;
  }
}

void Recording::WriteSets(std::vector<AssembledSet> sets) {
  for (AssembledSet& a : sets) {
    formats::FrameSet fs;
    fs.t_ns = a.trigger_ns;
    fs.images.resize(n_);
    const bool ambiguous = a.state == AssembledSet::State::kAmbiguous;
    std::vector<bool> doubled(n_, false);  // Their frames are left out: which one is right is unknown.
    for (int c : a.ambiguous_cameras) doubled[c] = true;
    {
      std::lock_guard<std::mutex> l(mu_);
      for (int c = 0; c < n_; ++c) {
        if (!a.frames[c]) continue;
        auto it = images_.find(a.frames[c]->handle);
        if (it == images_.end()) continue;
        if (!doubled[c]) fs.images[c] = std::move(it->second.image);
        images_.erase(it);
      }
    }
    if (a.state != AssembledSet::State::kComplete) {
      fs.integrity = ambiguous ? formats::FrameSet::Integrity::kMismatched : formats::FrameSet::Integrity::kIncomplete;
      if (summary_.flagged.size() < 1000) summary_.flagged.push_back(fmt::format("t={} count={}: {}", a.trigger_ns, a.trigger_count, a.problem));
    }
    if (!run_.on_frame_set) {
      if (writer_) writer_->Push(std::move(fs));
      continue;
    }
    auto shared = std::make_shared<const formats::FrameSet>(std::move(fs));
    run_.on_frame_set(shared);
    if (writer_) writer_->Push(*shared);  // The recording's own copy.
  }
}

void Recording::Run() {
  while (!Step(HostNowNs())) std::this_thread::sleep_for(std::chrono::milliseconds(10));
}

bool Recording::Step(int64_t now) {
  std::vector<AssembledSet> ready;
  {
    std::lock_guard<std::mutex> l(mu_);
    ready = assembler_->Poll(now);
    // Frames no set took (orphans, ambiguous leftovers) are freed once no set can claim them.
    for (auto it = images_.begin(); it != images_.end();) {
      it = it->second.stamp_ns < now - 2 * max_wait_ns_ - 1'000'000'000 ? images_.erase(it) : std::next(it);
    }
    if (!fatal_.ok()) stopped_ = fatal_.message();
  }
  WriteSets(std::move(ready));
  const RecordWriterStats ws = writer_ ? writer_->stats() : RecordWriterStats{};
  if (!ws.stopped.empty()) stopped_ = ws.stopped;
  const bool failed = !stopped_.empty();
  if (closing_ns_ == INT64_MAX && ((run_.duration_s > 0 && now - t0_ >= static_cast<int64_t>(run_.duration_s * 1e9)) || (run_.stop && run_.stop->load()))) {
    closing_ns_ = now;
  }
  const bool done = failed || (closing_ns_ != INT64_MAX && now >= closing_ns_ + max_latency_ns_ + max_wait_ns_ + 20'000'000);
  if (now >= next_status_ || done) {
    const double dt = std::max(1e-3, (now - last_status_ns_) * 1e-9);
    const RecordStatus st = MakeStatus(now, dt, ws);
    last_status_ns_ = now;
    next_status_ += static_cast<int64_t>(o_.status_interval_s * 1e9);
    if (run_.on_status && dt >= 0.5 * o_.status_interval_s) run_.on_status(st);
  }
  return done;
}

RecordStatus Recording::MakeStatus(int64_t now, double dt, const RecordWriterStats& ws) {
  RecordStatus st;
  st.elapsed_s = (now - t0_) * 1e-9;
  {
    std::lock_guard<std::mutex> l(mu_);
    const AssemblerStats& as = assembler_->stats();
    for (int c = 0; c < n_; ++c) {
      st.fps.push_back((as.frames[c] - frames_at_status_[c]) / dt);
      frames_at_status_[c] = as.frames[c];
      st.lost_frames += as.dropped[c];
      const double quiet = (now - std::max(last_frame_ns_[c], t0_)) * 1e-9;
      if (quiet > 0.5 && !cam_silent_[c]) st.warnings.push_back(fmt::format("camera {} silent for {:.1f} s", c, quiet));
      if (quiet <= 0.5 && cam_silent_[c]) st.warnings.push_back(fmt::format("camera {} back", c));
      cam_silent_[c] = quiet > 0.5;
    }
    st.flagged_sets = as.incomplete + as.ambiguous;
    st.imu_lost = link_stats_.lost;
    if (src_.imu_port || src_.imu) {
      const double quiet = (now - std::max(last_imu_ns_, t0_)) * 1e-9;
      const bool silent = quiet > 10.0 / o_.imu.rate_hz;
      if (silent && !imu_silent_) st.warnings.push_back(fmt::format("imu silent for {:.2f} s", quiet));
      if (!silent && imu_silent_) st.warnings.push_back("imu back");
      imu_silent_ = silent;
      if (link_stats_.crc_errors > crc_at_status_) st.warnings.push_back(fmt::format("imu: {} bad packets", link_stats_.crc_errors - crc_at_status_));
      crc_at_status_ = link_stats_.crc_errors;
    }
  }
  st.writer_drops = ws.sets_dropped + ws.imu_dropped;
  st.imu_hz = (ws.imu_written - imu_at_status_) / dt;
  imu_at_status_ = ws.imu_written;
  st.write_mb_s = (ws.bytes_written - bytes_at_status_) / dt / 1e6;
  bytes_at_status_ = ws.bytes_written;
  st.queue_bytes = ws.queue_bytes;
  const std::optional<uint64_t> free_bytes = writer_ ? FreeBytesFor(run_.out) : std::nullopt;
  st.disk_free_gb = free_bytes ? *free_bytes / 1e9 : -1;
  return st;
}

void Recording::JoinCapture() {
  stop_capture_ = true;
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
}

void Recording::StopCapture() {
  t_end_ = std::min(closing_ns_.load(), HostNowNs());
  stop_capture_ = true;
  src_.cameras->Stop();
  if (src_.trigger) src_.trigger->Stop();
  if (src_.imu) src_.imu->Stop();
  JoinCapture();
  std::vector<AssembledSet> rest;
  {
    std::lock_guard<std::mutex> l(mu_);
    rest = assembler_->Poll(HostNowNs(), /*flush=*/true);
  }
  WriteSets(std::move(rest));
  if (run_.before_close) run_.before_close();
}

std::map<std::string, std::string> Recording::Metadata(const RecordSummary& s) const {
  std::map<std::string, std::string> md = s.ToMetadata();
  for (const std::string& d : src_.cameras->Describe()) md["cameras"] += d + "\n";
  md["trigger"] = src_.trigger ? src_.trigger->Describe() : std::string("MCU trigger packets on ") + o_.imu.port;
  md["imu"] = src_.imu_port ? fmt::format("{} at {} baud, {}", o_.imu.port, o_.imu.baud, EnumToString(o_.imu.protocol, kLinkProtocolNames))
              : src_.imu    ? src_.imu->Describe()
                            : std::string("none");
  md["rig"] = (o_.camchain.empty() ? "the rig of " + o_.replay.log : o_.camchain) + " (attached as rig/camchain.yaml, rig/imu.yaml)";
  md["config"] = DumpOptionsYaml(o_);
  return md;
}

void FillWritten(const RecordWriterStats& w, RecordSummary* s) {
  s->sets_written = w.sets_written;
  s->sets_dropped = w.sets_dropped;
  s->imu_written = w.imu_written;
  s->imu_dropped = w.imu_dropped;
  s->files = w.paths;
  if (s->stopped.empty()) s->stopped = w.stopped;
}

Result<RecordSummary> Recording::Finish() {
  RecordSummary& summary = summary_;
  const AssemblerStats& as = assembler_->stats();
  summary.duration_s = (t_end_ - t0_) * 1e-9;
  summary.trigger_edges = edges_;
  summary.missed_triggers = as.missed_triggers;
  summary.sets = as.sets, summary.complete = as.complete, summary.incomplete = as.incomplete, summary.ambiguous = as.ambiguous;
  summary.orphan_frames = as.orphan_frames;
  summary.frames = as.frames;
  summary.frames_dropped = as.dropped;
  summary.error_frames = src_.cameras->stats().error_frames;
  summary.imu_samples = link_stats_.samples;
  summary.imu_lost = link_stats_.lost;
  summary.imu_link_frames_lost = link_stats_.link_frames_lost;
  summary.imu_crc_errors = link_stats_.crc_errors;
  summary.imu_bytes_skipped = link_stats_.bytes_skipped;
  summary.imu_rate_hz = summary.duration_s > 0 ? summary.imu_samples / summary.duration_s : 0;
  summary.clock_drift_ppm = drift_ppm_;
  summary.imu_configured = src_.imu_port != nullptr || src_.imu != nullptr;
  summary.stopped = stopped_;
  if (!writer_) return summary;
  // The metadata is made by the writer once its queues are drained, so its counts are the file's.
  Result<RecordWriterStats> final_stats = writer_->Stop([&](const RecordWriterStats& w) {
    RecordSummary final_summary = summary;
    FillWritten(w, &final_summary);
    return Metadata(final_summary);
  });
  if (!final_stats.ok()) {
    const RecordWriterStats w = writer_->stats();
    const std::string last = w.paths.empty() ? run_.out : w.paths.back();
    if (fs::exists(last)) {  // Stopped early (watchdog, write error) but closed and valid.
      FillWritten(w, &summary);
      if (summary.stopped.empty()) summary.stopped = final_stats.status().message();
      return summary;
    }
    return final_stats.status().WithContext(
        fmt::format("record: {} could not be finished; {}.partial holds what was written (omni recover {}.partial --out {})", last, last, last, last));
  }
  FillWritten(*final_stats, &summary);
  return summary;
}

}  // namespace

Result<RecordSummary> Record(const RecordOptions& o, const Rig& rig, RecordSources src, const RecordRun& run) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  Recording r(o, rig, std::move(src), run);
  OMNI_RETURN_IF_ERROR(r.Setup());
  OMNI_RETURN_IF_ERROR(r.StartCapture());
  r.Run();
  r.StopCapture();
  return r.Finish();
}

}  // namespace omni::recorder
