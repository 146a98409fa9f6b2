#include "omni/recorder/recorder.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/recorder/frame_sets.h"
#include "omni/recorder/imu_link.h"
#include "omni/recorder/record_writer.h"

namespace omni::recorder {
namespace {

namespace fs = std::filesystem;

std::vector<int64_t> LatenciesNs(const RecordOptions::Sets& sets) {
  std::vector<int64_t> ns;
  for (double ms : sets.latency_ms) ns.push_back(static_cast<int64_t>(ms * 1e6));
  return ns;
}

V4L2CameraOptions V4L2Of(const RecordOptions::Cameras& c) {
  V4L2CameraOptions v;
  v.devices = c.devices, v.width = c.width, v.height = c.height, v.format = c.format, v.fps = c.fps;
  v.buffers = c.buffers, v.exposure_us = c.exposure_us, v.gain = c.gain, v.readout_us = c.readout_us;
  return v;
}

std::string Join(const std::vector<uint64_t>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + std::to_string(v[i]);
  return s;
}

}  // namespace

Status RecordOptions::Validate() const {
  if (camchain.empty() && cameras.source != "replay") return InvalidArgumentError("camchain: no rig calibration given");
  if (cameras.source != "v4l2" && cameras.source != "replay") return InvalidArgumentError("cameras.source: '" + cameras.source + "' is not v4l2 or replay");
  if (trigger.source != "gpio-out" && trigger.source != "gpio-in" && trigger.source != "serial" && trigger.source != "replay") {
    return InvalidArgumentError("trigger.source: '" + trigger.source + "' is not gpio-out, gpio-in, serial or replay");
  }
  if ((trigger.source == "replay") != (cameras.source == "replay")) {
    return InvalidArgumentError("cameras.source and trigger.source: replay cameras come with the replay trigger (both or neither)");
  }
  if (trigger.source == "serial" && (imu.port.empty() || imu.protocol != "omnikit")) {
    return InvalidArgumentError("trigger.source serial: the MCU's trigger packets need imu.port with imu.protocol omnikit");
  }
  if (imu.source != "serial" && imu.source != "replay") return InvalidArgumentError("imu.source: '" + imu.source + "' is not serial or replay");
  if (imu.source == "replay" && cameras.source != "replay") return InvalidArgumentError("imu.source replay: the replayed IMU comes with the replay cameras");
  if (writer.throttle_mb_s < 0) return InvalidArgumentError("writer.throttle_mb_s must be >= 0");
  if (imu.protocol != "mavlink" && imu.protocol != "omnikit") return InvalidArgumentError("imu.protocol: '" + imu.protocol + "' is not mavlink or omnikit");
  if (imu.timesync_hz < 0 || imu.timesync_hz > 100) return InvalidArgumentError(fmt::format("imu.timesync_hz: {} (0 to 100)", imu.timesync_hz));
  if (imu.rate_hz <= 0) return InvalidArgumentError("imu.rate_hz must be > 0");
  if (sets.match_window_ms <= 0 || sets.max_wait_ms <= sets.match_window_ms) return InvalidArgumentError("sets: need 0 < match_window_ms < max_wait_ms");
  if (!formats::CompressionFromString(writer.compression).ok()) return InvalidArgumentError("writer.compression: '" + writer.compression + "' is not lz4, zstd or none");
  if (writer.chunk_s <= 0 || writer.chunk_s > 10) return InvalidArgumentError(fmt::format("writer.chunk_s: {} (0 to 10 s)", writer.chunk_s));
  if (writer.chunk_mb < 1 || writer.max_queue_mb < 16 || writer.split_mb < 0 || writer.split_s < 0 || writer.min_free_mb < 0) {
    return InvalidArgumentError("writer: chunk_mb >= 1, max_queue_mb >= 16, split_mb / split_s / min_free_mb >= 0");
  }
  if (status_interval_s <= 0) return InvalidArgumentError("status_interval_s must be > 0");
  if (cameras.source == "replay" && replay.log.empty()) return InvalidArgumentError("replay.log: the replay cameras need a log");
  for (const std::string& f : replay.faults) OMNI_RETURN_IF_ERROR(ParseReplayFault(f).status());
  if (cameras.source == "v4l2") {
    OMNI_RETURN_IF_ERROR(V4L2Of(cameras).Validate());
  }
  return Status::Ok();
}

void RecordOptions::ResolvePaths(const std::string& dir) {
  // Paths written in the file are relative to it; the defaults name the shipped rig (hw/...),
  // resolved from the executable's data folder when the rig is loaded (LoadRig).
  const RecordOptions defaults;
  if (camchain != defaults.camchain) camchain = ResolveRelativeTo(dir, camchain);
  if (imu_calibration != defaults.imu_calibration) imu_calibration = ResolveRelativeTo(dir, imu_calibration);
  replay.log = ResolveRelativeTo(dir, replay.log);
}

Result<RecordOptions> LoadRecordOptions(const std::string& path) {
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
  if (o.cameras.source == "replay") {
    ReplayRigOptions r;
    r.log = o.replay.log;
    r.rate_hz = o.trigger.rate_hz;
    r.latency_ns = LatenciesNs(o.sets);
    r.jitter_ms = o.replay.jitter_ms;
    r.delivery_ms = o.replay.delivery_ms;
    r.seed = o.replay.seed;
    for (const std::string& f : o.replay.faults) r.faults.push_back(*ParseReplayFault(f));
    OMNI_ASSIGN_OR_RETURN(s.replay, ReplayRig::Open(r));
    s.cameras = s.replay->Cameras();
    s.trigger = s.replay->Trigger();
    if (o.imu.source == "replay") s.imu = s.replay->Imu();
  } else {
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<V4L2Cameras> cams, V4L2Cameras::Open(V4L2Of(o.cameras)));
    s.cameras = std::move(cams);
    if (o.trigger.source != "serial") {
      GpioTriggerOptions g;
      g.mode = o.trigger.source == "gpio-out" ? GpioTriggerOptions::Mode::kOutput : GpioTriggerOptions::Mode::kInput;
      g.chip = o.trigger.chip, g.line = o.trigger.line, g.active_low = o.trigger.active_low;
      g.rate_hz = o.trigger.rate_hz, g.pulse_us = o.trigger.pulse_us;
      OMNI_ASSIGN_OR_RETURN(std::unique_ptr<GpioTrigger> t, GpioTrigger::Open(g));
      s.trigger = std::move(t);
    }
  }
  if (o.imu.source == "serial" && !o.imu.port.empty()) {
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
  std::string s = fmt::format("recorded {:.1f} s into {}\n", duration_s, files.empty() ? std::string("(nothing)") : files.front() + (files.size() > 1 ? fmt::format(" (+{} splits)", files.size() - 1) : ""));
  s += fmt::format("  trigger edges {} (missed {}); frame sets {}: {} complete, {} incomplete, {} ambiguous\n", trigger_edges, missed_triggers, sets, complete, incomplete,
                   ambiguous);
  s += fmt::format("  written {} sets, dropped by the writer {}; orphan frames {}\n", sets_written, sets_dropped, orphan_frames);
  s += fmt::format("  frames per camera {}; dropped (sequence gaps) {}; driver error frames {}\n", Join(frames), Join(frames_dropped), Join(error_frames));
  if (!imu_configured) {
    s += "  imu: none configured\n";
  } else {
    s += fmt::format("  imu {} samples ({:.1f} Hz), written {}, dropped {}, lost {} (link frames lost {}), bad packets {} ({} bytes skipped), clock drift {:.1f} ppm\n",
                   imu_samples, imu_rate_hz, imu_written, imu_dropped, imu_lost, imu_link_frames_lost, imu_crc_errors, imu_bytes_skipped, clock_drift_ppm);
  }
  for (size_t i = 0; i < flagged.size() && i < 10; ++i) s += "  flagged: " + flagged[i] + "\n";
  if (flagged.size() > 10) s += fmt::format("  ... {} more flagged sets (metadata omni_record.flagged_sets)\n", flagged.size() - 10);
  if (!stopped.empty()) s += "  STOPPED EARLY: " + stopped + "\n";
  return s;
}

Result<RecordSummary> Record(const RecordOptions& o, const Rig& rig, RecordSources src, const RecordRun& run) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  if (!src.cameras) return InvalidArgumentError("record: no camera source");
  const int n = src.cameras->num_cameras();
  if (n != rig.num_cameras()) {
    return InvalidArgumentError(fmt::format("record: {} cameras in the source, {} in the rig ({})", n, rig.num_cameras(), o.camchain));
  }
  if (!o.sets.latency_ms.empty() && static_cast<int>(o.sets.latency_ms.size()) != n) {
    return InvalidArgumentError(fmt::format("sets.latency_ms: {} values for {} cameras", o.sets.latency_ms.size(), n));
  }
  AssemblerOptions ao;
  ao.num_cameras = n;
  ao.latency_ns = LatenciesNs(o.sets);
  ao.match_window_ns = static_cast<int64_t>(o.sets.match_window_ms * 1e6);
  ao.max_wait_ns = static_cast<int64_t>(o.sets.max_wait_ms * 1e6);
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<FrameSetAssembler> assembler, FrameSetAssembler::Create(ao));

  RecordWriterOptions wo;
  wo.path = run.out;
  wo.max_queued_bytes = static_cast<uint64_t>(o.writer.max_queue_mb) << 20;
  wo.split_bytes = static_cast<uint64_t>(o.writer.split_mb) << 20;
  wo.split_s = o.writer.split_s;
  wo.min_free_bytes = static_cast<uint64_t>(o.writer.min_free_mb) << 20;
  wo.flush_interval_s = o.writer.chunk_s;
  wo.log.mcap.compression = *formats::CompressionFromString(o.writer.compression);
  wo.log.mcap.chunk_duration_ns = static_cast<int64_t>(o.writer.chunk_s * 1e9);
  wo.log.mcap.chunk_size_bytes = static_cast<uint64_t>(o.writer.chunk_mb) << 20;
  wo.log.mcap.compression_level = wo.log.mcap.compression == formats::Compression::kZstd ? 1 : 0;
  wo.log.mcap.data_crc = false;  // Each chunk has its CRC; a second pass over the compressed bytes costs ~5% of a core.
  wo.throttle_bytes_per_s = o.writer.throttle_mb_s * 1e6;
  std::unique_ptr<RecordWriter> writer;  // Null: nothing recorded (a live pipeline only consumes).
  if (!run.out.empty()) {
    OMNI_ASSIGN_OR_RETURN(writer, RecordWriter::Start(rig, wo));
  }
  if (run.on_writer) run.on_writer(writer.get());

  std::mutex mu;  // Guards the assembler, the images and the counters below.
  std::map<uint64_t, CameraFrame> images;
  uint64_t next_handle = 0, edges = 0;
  std::vector<int64_t> last_frame_ns(n, 0);
  int64_t last_imu_ns = 0;
  ImuLink link(o.imu.protocol == "mavlink" ? LinkProtocol::kMavlink : LinkProtocol::kOmnikit, 30.0, o.imu.rate_hz);
  ImuLinkStats link_stats;
  double drift_ppm = 0;
  Status fatal = Status::Ok();
  std::atomic<bool> stop_capture{false};
  // Once the recording ends, edges after this are ignored and the frames of the edges before it
  // get their max wait to arrive (the last sets are not cut short).
  std::atomic<int64_t> closing_ns{INT64_MAX};
  int64_t max_latency_ns = 0;
  for (int64_t l : ao.latency_ns) max_latency_ns = std::max(max_latency_ns, l);
  std::vector<int64_t> ignored_edges;  // After closing_ns; their frames are not orphans.
  const auto belongs_to_ignored_edge = [&](const CameraFrame& f) {
    const int64_t latency = ao.latency_ns.empty() ? 0 : ao.latency_ns[f.camera];
    for (int64_t e : ignored_edges) {
      if (std::llabs(f.stamp_ns - e - latency) <= ao.match_window_ns) return true;
    }
    return f.stamp_ns - latency > closing_ns + ao.match_window_ns;  // Its edge is not reported yet.
  };

  const auto add_edges = [&](const std::vector<TriggerEdge>& e) {
    for (const TriggerEdge& t : e) {
      if (t.stamp_ns > closing_ns) {
        ignored_edges.push_back(t.stamp_ns);
        continue;
      }
      assembler->AddTrigger(t.stamp_ns, t.count);
      ++edges;
    }
  };
  const auto fail = [&](const Status& s) {
    std::lock_guard<std::mutex> l(mu);
    if (fatal.ok()) fatal = s;
  };

  OMNI_RETURN_IF_ERROR(src.cameras->Start());
  if (src.trigger) OMNI_RETURN_IF_ERROR(src.trigger->Start());
  const int64_t t0 = HostNowNs();
  std::vector<std::thread> threads;
  threads.emplace_back([&] {
    std::vector<CameraFrame> frames;
    while (!stop_capture) {
      frames.clear();
      Status s = src.cameras->Wait(20, &frames);
      if (!s.ok()) return fail(s.WithContext("cameras"));
      std::lock_guard<std::mutex> l(mu);
      for (CameraFrame& f : frames) {
        if (closing_ns != INT64_MAX && belongs_to_ignored_edge(f)) continue;
        const uint64_t h = next_handle++;
        assembler->AddFrame({f.camera, f.stamp_ns, f.sequence, h});
        last_frame_ns[f.camera] = HostNowNs();
        images.emplace(h, std::move(f));
      }
    }
  });
  if (src.trigger) {
    threads.emplace_back([&] {
      std::vector<TriggerEdge> e;
      while (!stop_capture) {
        e.clear();
        Status s = src.trigger->Wait(20, &e);
        if (!s.ok()) return fail(s.WithContext("trigger"));
        std::lock_guard<std::mutex> l(mu);
        add_edges(e);
      }
    });
  }
  if (src.imu_port) {
    threads.emplace_back([&] {
      std::vector<uint8_t> buf(4096);
      std::vector<LinkImuSample> samples;
      std::vector<TriggerEdge> mcu_edges;
      const bool mavlink = o.imu.protocol == "mavlink";
      const int64_t sync_period = o.imu.timesync_hz > 0 ? static_cast<int64_t>(1e9 / o.imu.timesync_hz) : 0;
      int64_t next_sync = HostNowNs();
      uint8_t seq = 0;
      while (!stop_capture) {
        if (mavlink && sync_period > 0 && HostNowNs() >= next_sync) {
          const std::vector<uint8_t> req = link.TimesyncRequest(HostNowNs(), seq++);
          Status w = src.imu_port->Write(req.data(), req.size());
          if (!w.ok()) return fail(w.WithContext("imu"));
          next_sync += sync_period;
        }
        Result<size_t> got = src.imu_port->Read(buf.data(), buf.size(), 10);
        if (!got.ok()) return fail(got.status().WithContext("imu"));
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
          if (writer) writer->Push(m, s.device_ns);
          if (run.on_imu) run.on_imu(m);
        }
        std::lock_guard<std::mutex> l(mu);
        if (!samples.empty()) last_imu_ns = recv;
        add_edges(mcu_edges);
        link_stats = link.stats();
        drift_ppm = link.drift_ppm();
      }
    });
  }
  if (src.imu) {  // Decoded samples on the host clock (the replay's IMU).
    OMNI_RETURN_IF_ERROR(src.imu->Start());
    threads.emplace_back([&] {
      std::vector<formats::ImuSample> samples;
      const int64_t period = static_cast<int64_t>(1e9 / o.imu.rate_hz);
      int64_t last = -1;
      while (!stop_capture) {
        samples.clear();
        Status s = src.imu->Wait(20, &samples);
        if (!s.ok()) return fail(s.WithContext("imu"));
        uint64_t lost = 0;
        for (const formats::ImuSample& m : samples) {
          if (last >= 0) lost += SamplesMissing(m.t_ns - last, period);  // As ImuLink counts them.
          last = m.t_ns;
          if (writer) writer->Push(m);
          if (run.on_imu) run.on_imu(m);
        }
        std::lock_guard<std::mutex> l(mu);
        if (!samples.empty()) last_imu_ns = HostNowNs();
        link_stats.samples += samples.size();
        link_stats.lost += lost;
      }
    });
  }

  RecordSummary summary;
  const auto write_sets = [&](std::vector<AssembledSet> sets) {
    for (AssembledSet& a : sets) {
      formats::FrameSet fs;
      fs.t_ns = a.trigger_ns;
      fs.images.resize(n);
      const bool ambiguous = a.state == AssembledSet::State::kAmbiguous;
      std::vector<bool> doubled(n, false);  // Their frames are left out: which one is right is unknown.
      for (int c : a.ambiguous_cameras) doubled[c] = true;
      {
        std::lock_guard<std::mutex> l(mu);
        for (int c = 0; c < n; ++c) {
          if (!a.frames[c]) continue;
          auto it = images.find(a.frames[c]->handle);
          if (it == images.end()) continue;
          if (!doubled[c]) fs.images[c] = std::move(it->second.image);
          images.erase(it);
        }
      }
      if (a.state != AssembledSet::State::kComplete) {
        fs.integrity = ambiguous ? formats::FrameSet::Integrity::kMismatched : formats::FrameSet::Integrity::kIncomplete;
        if (summary.flagged.size() < 1000) summary.flagged.push_back(fmt::format("t={} count={}: {}", a.trigger_ns, a.trigger_count, a.problem));
      }
      if (!run.on_frame_set) {
        if (writer) writer->Push(std::move(fs));
        continue;
      }
      auto shared = std::make_shared<const formats::FrameSet>(std::move(fs));
      run.on_frame_set(shared);
      if (writer) writer->Push(*shared);  // The recording's own copy.
    }
  };

  const int64_t status_period = static_cast<int64_t>(o.status_interval_s * 1e9);
  int64_t next_status = t0 + status_period;
  std::vector<uint64_t> frames_at_status(n, 0);
  uint64_t imu_at_status = 0, bytes_at_status = 0;
  int64_t last_status_ns = t0;
  std::vector<bool> cam_silent(n, false);
  bool imu_silent = false;
  uint64_t crc_at_status = 0;
  std::string stopped;
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const int64_t now = HostNowNs();
    std::vector<AssembledSet> ready;
    {
      std::lock_guard<std::mutex> l(mu);
      ready = assembler->Poll(now);
      // Frames no set took (orphans, ambiguous leftovers) are freed once no set can claim them.
      for (auto it = images.begin(); it != images.end();) {
        it = it->second.stamp_ns < now - 2 * ao.max_wait_ns - 1'000'000'000 ? images.erase(it) : std::next(it);
      }
      if (!fatal.ok()) stopped = fatal.message();
    }
    write_sets(std::move(ready));
    const RecordWriterStats ws = writer ? writer->stats() : RecordWriterStats{};
    if (!ws.stopped.empty()) stopped = ws.stopped;
    const bool failed = !stopped.empty();
    if (closing_ns == INT64_MAX && ((run.duration_s > 0 && now - t0 >= static_cast<int64_t>(run.duration_s * 1e9)) || (run.stop && run.stop->load()))) {
      closing_ns = now;
    }
    const bool done = failed || (closing_ns != INT64_MAX && now >= closing_ns + max_latency_ns + ao.max_wait_ns + 20'000'000);
    if (now >= next_status || done) {
      RecordStatus st;
      st.elapsed_s = (now - t0) * 1e-9;
      const double dt = std::max(1e-3, (now - last_status_ns) * 1e-9);
      {
        std::lock_guard<std::mutex> l(mu);
        const AssemblerStats& as = assembler->stats();
        for (int c = 0; c < n; ++c) {
          st.fps.push_back((as.frames[c] - frames_at_status[c]) / dt);
          frames_at_status[c] = as.frames[c];
          st.lost_frames += as.dropped[c];
          const double quiet = (now - std::max(last_frame_ns[c], t0)) * 1e-9;
          if (quiet > 0.5 && !cam_silent[c]) st.warnings.push_back(fmt::format("camera {} silent for {:.1f} s", c, quiet));
          if (quiet <= 0.5 && cam_silent[c]) st.warnings.push_back(fmt::format("camera {} back", c));
          cam_silent[c] = quiet > 0.5;
        }
        st.flagged_sets = as.incomplete + as.ambiguous;
        st.imu_lost = link_stats.lost;
        if (src.imu_port || src.imu) {
          const double quiet = (now - std::max(last_imu_ns, t0)) * 1e-9;
          const bool silent = quiet > 10.0 / o.imu.rate_hz;
          if (silent && !imu_silent) st.warnings.push_back(fmt::format("imu silent for {:.2f} s", quiet));
          if (!silent && imu_silent) st.warnings.push_back("imu back");
          imu_silent = silent;
          if (link_stats.crc_errors > crc_at_status) st.warnings.push_back(fmt::format("imu: {} bad packets", link_stats.crc_errors - crc_at_status));
          crc_at_status = link_stats.crc_errors;
        }
      }
      st.writer_drops = ws.sets_dropped + ws.imu_dropped;
      st.imu_hz = (ws.imu_written - imu_at_status) / dt;
      imu_at_status = ws.imu_written;
      st.write_mb_s = (ws.bytes_written - bytes_at_status) / dt / 1e6;
      bytes_at_status = ws.bytes_written;
      st.queue_bytes = ws.queue_bytes;
      const std::optional<uint64_t> free_bytes = writer ? FreeBytesFor(run.out) : std::nullopt;
      st.disk_free_gb = free_bytes ? *free_bytes / 1e9 : -1;
      last_status_ns = now;
      next_status += status_period;
      if (run.on_status && dt >= 0.5 * o.status_interval_s) run.on_status(st);
    }
    if (done) break;
  }
  const int64_t t_end = std::min(closing_ns.load(), HostNowNs());
  stop_capture = true;
  src.cameras->Stop();
  if (src.trigger) src.trigger->Stop();
  if (src.imu) src.imu->Stop();
  for (std::thread& t : threads) t.join();
  std::vector<AssembledSet> rest;
  {
    std::lock_guard<std::mutex> l(mu);
    rest = assembler->Poll(HostNowNs(), /*flush=*/true);
  }
  write_sets(std::move(rest));
  if (run.before_close) run.before_close();

  const AssemblerStats& as = assembler->stats();
  const CameraSourceStats cs = src.cameras->stats();
  summary.duration_s = (t_end - t0) * 1e-9;
  summary.trigger_edges = edges;
  summary.missed_triggers = as.missed_triggers;
  summary.sets = as.sets, summary.complete = as.complete, summary.incomplete = as.incomplete, summary.ambiguous = as.ambiguous;
  summary.orphan_frames = as.orphan_frames;
  summary.frames = as.frames;
  summary.frames_dropped = as.dropped;
  summary.error_frames = cs.error_frames;
  summary.imu_samples = link_stats.samples;
  summary.imu_lost = link_stats.lost;
  summary.imu_link_frames_lost = link_stats.link_frames_lost;
  summary.imu_crc_errors = link_stats.crc_errors;
  summary.imu_bytes_skipped = link_stats.bytes_skipped;
  summary.imu_rate_hz = summary.duration_s > 0 ? summary.imu_samples / summary.duration_s : 0;
  summary.clock_drift_ppm = drift_ppm;
  summary.imu_configured = src.imu_port != nullptr || src.imu != nullptr;
  summary.stopped = stopped;
  const auto fill_written = [](const RecordWriterStats& w, RecordSummary* s) {
    s->sets_written = w.sets_written;
    s->sets_dropped = w.sets_dropped;
    s->imu_written = w.imu_written;
    s->imu_dropped = w.imu_dropped;
    s->files = w.paths;
    if (s->stopped.empty()) s->stopped = w.stopped;
  };
  std::vector<std::string> cameras = src.cameras->Describe();
  const std::string trigger = src.trigger ? src.trigger->Describe() : std::string("MCU trigger packets on ") + o.imu.port;
  if (!writer) return summary;
  // The metadata is made by the writer once its queues are drained, so its counts are the file's.
  Result<RecordWriterStats> final_stats = writer->Stop([&](const RecordWriterStats& w) {
    RecordSummary final_summary = summary;
    fill_written(w, &final_summary);
    std::map<std::string, std::string> md = final_summary.ToMetadata();
    for (const std::string& d : cameras) md["cameras"] += d + "\n";
    md["trigger"] = trigger;
    md["imu"] = src.imu_port ? fmt::format("{} at {} baud, {}", o.imu.port, o.imu.baud, o.imu.protocol) : src.imu ? src.imu->Describe() : std::string("none");
    md["rig"] = (o.camchain.empty() ? "the rig of " + o.replay.log : o.camchain) + " (attached as rig/camchain.yaml, rig/imu.yaml)";
    md["config"] = DumpOptionsYaml(o);
    return md;
  });
  if (!final_stats.ok()) {
    const RecordWriterStats w = writer->stats();
    const std::string last = w.paths.empty() ? run.out : w.paths.back();
    if (fs::exists(last)) {  // Stopped early (watchdog, write error) but closed and valid.
      fill_written(w, &summary);
      if (summary.stopped.empty()) summary.stopped = final_stats.status().message();
      return summary;
    }
    return final_stats.status().WithContext(
        fmt::format("record: {} could not be finished; {}.partial holds what was written (omni recover {}.partial --out {})", last, last, last, last));
  }
  fill_written(*final_stats, &summary);
  return summary;
}

}  // namespace omni::recorder
