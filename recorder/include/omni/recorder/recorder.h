#pragma once
// `omni record`: cameras, trigger and IMU into one log. A capture thread per source (cameras: one
// poll over all of them; trigger; IMU serial link) feeds the frame-set assembler; the main loop
// writes each set as its cameras arrive (or its wait ends) and the IMU samples as they come,
// through the RecordWriter (bounded queues, one writer thread: capture never waits for the disk).
// Once a second a RecordStatus goes to the caller; at the end a RecordSummary, also stored in the
// last file as metadata "omni_record" beside the rig calibration (attachments rig/*.yaml).
#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "omni/core/rig.h"
#include "omni/core/status.h"
#include "omni/recorder/gpio_trigger.h"
#include "omni/recorder/replay_rig.h"
#include "omni/recorder/serial.h"
#include "omni/recorder/sources.h"
#include "omni/recorder/v4l2_camera.h"

namespace omni::recorder {

// record.yaml (every field: `omni record --dump-config`).
struct RecordOptions {
  std::string camchain = "hw/omninxt/fisheye_cams.yaml";  // Kalibr camchain of the rig (relative to the config file).
  std::string imu_calibration = "hw/omninxt/imu.yaml";    // Kalibr IMU noise file ("" for none).
  struct Cameras {
    std::string source = "v4l2";  // v4l2, or replay (frames from replay.log).
    std::vector<std::string> devices = {"/dev/video0", "/dev/video1", "/dev/video2", "/dev/video3"};
    int width = 1280, height = 800;
    std::string format = "GREY";
    double fps = 20.0;
    int buffers = 6;
    double exposure_us = 0.0;
    double gain = -1.0;
    double readout_us = 0.0;
    template <typename V>
    void VisitFields(V& v) {
      v.Field("source", &source, "v4l2 or replay (frames served from replay.log)");
      v.Field("devices", &devices, "V4L2 device per rig camera, in the rig's order");
      v.Field("width", &width, "pixels (the driver must offer exactly this)");
      v.Field("height", &height, "pixels");
      v.Field("format", &format, "GREY, YUYV or MJPG (stored as mono8)");
      v.Field("fps", &fps, "frame interval asked of the driver, Hz (triggered sensors follow the trigger)");
      v.Field("buffers", &buffers, "mmap buffers per camera");
      v.Field("exposure_us", &exposure_us, "manual exposure, us (0: keep the camera's setting)");
      v.Field("gain", &gain, "V4L2 gain (-1: keep)");
      v.Field("readout_us", &readout_us, "end-of-frame stamps: exposure end to stamp, us (sensor readout)");
    }
  } cameras;
  struct Trigger {
    std::string source = "gpio-out";  // gpio-out, gpio-in, serial (the MCU's trigger packets) or replay.
    std::string chip = "gpiochip0";
    int line = 0;
    bool active_low = false;
    double rate_hz = 20.0;
    double pulse_us = 1000.0;
    template <typename V>
    void VisitFields(V& v) {
      v.Field("source", &source, "gpio-out (drive the line), gpio-in (stamp an external trigger), serial (MCU packets on imu.port) or replay");
      v.Field("chip", &chip, "GPIO chip: name, path, label or number");
      v.Field("line", &line, "GPIO line offset");
      v.Field("active_low", &active_low, "the trigger line is inverted");
      v.Field("rate_hz", &rate_hz, "trigger rate, Hz (gpio-in: expected, to count missed edges)");
      v.Field("pulse_us", &pulse_us, "gpio-out pulse width, us");
    }
  } trigger;
  struct Imu {
    std::string source = "serial";  // serial (a flight controller / MCU on port) or replay (the replay log's IMU).
    std::string port;              // "" records without an IMU.
    int baud = 921600;
    std::string protocol = "mavlink";  // mavlink (PX4 HIGHRES_IMU + TIMESYNC) or omnikit (firmware/).
    double timesync_hz = 10.0;
    double rate_hz = 500.0;        // Expected, for the gap warning.
    template <typename V>
    void VisitFields(V& v) {
      v.Field("source", &source, "serial (the flight controller / MCU on port) or replay (replay.log's IMU, with the replay cameras)");
      v.Field("port", &port, "serial port of the flight controller / MCU (\"\": no IMU)");
      v.Field("baud", &baud, "baud rate");
      v.Field("protocol", &protocol, "mavlink or omnikit");
      v.Field("timesync_hz", &timesync_hz, "MAVLink TIMESYNC requests per second (0: none)");
      v.Field("rate_hz", &rate_hz, "expected IMU rate, Hz (gaps of 10 periods are reported)");
    }
  } imu;
  struct Sets {
    std::vector<double> latency_ms;  // Per camera (empty: all 0).
    double match_window_ms = 5.0;
    double max_wait_ms = 100.0;
    template <typename V>
    void VisitFields(V& v) {
      v.Field("latency_ms", &latency_ms, "per camera: mid-exposure stamp - trigger edge, ms (empty: 0)");
      v.Field("match_window_ms", &match_window_ms, "a frame belongs to an edge within this, ms");
      v.Field("max_wait_ms", &max_wait_ms, "a set waits this long for its cameras, ms");
    }
  } sets;
  struct Writer {
    std::string compression = "lz4";
    double chunk_s = 1.0;
    int chunk_mb = 1;
    int max_queue_mb = 512;
    int split_mb = 0;
    double split_s = 0.0;
    int min_free_mb = 1024;
    double throttle_mb_s = 0.0;
    template <typename V>
    void VisitFields(V& v) {
      v.Field("compression", &compression, "chunk compression: lz4, zstd or none");
      v.Field("chunk_s", &chunk_s, "a chunk closes after this much log or wall time, s (what a crash can lose)");
      v.Field("chunk_mb", &chunk_mb, "or at this size, MB (1: about an image a chunk; larger chunks cost the kernel more, see scripts/bench_recorder)");
      v.Field("max_queue_mb", &max_queue_mb, "frame-set queue budget, MB; beyond it new sets are dropped and counted");
      v.Field("split_mb", &split_mb, "start a new file past this size, MB (0: never)");
      v.Field("split_s", &split_s, "or this much log time, s (0: never)");
      v.Field("min_free_mb", &min_free_mb, "stop cleanly before the disk has less free, MB");
      v.Field("throttle_mb_s", &throttle_mb_s, "write at most this fast, MB/s (0: no limit; for testing a slow disk)");
    }
  } writer;
  struct Replay {
    std::string log;
    double jitter_ms = 0.5;
    double delivery_ms = 8.0;
    std::vector<std::string> faults;
    uint64_t seed = 1;
    template <typename V>
    void VisitFields(V& v) {
      v.Field("log", &log, "log whose frame sets the fake cameras serve (relative to the config file)");
      v.Field("jitter_ms", &jitter_ms, "uniform +- on each frame's stamp, ms");
      v.Field("delivery_ms", &delivery_ms, "stamp -> the frame reaches the host, ms");
      v.Field("faults", &faults, "drop:CAM:EDGE, late:CAM:EDGE:MS, stall:CAM:EDGE:COUNT, stop:CAM:EDGE, imu-gap:EDGE:MS");
      int64_t s = static_cast<int64_t>(seed);
      v.Field("seed", &s, "jitter seed");
      seed = static_cast<uint64_t>(s);
    }
  } replay;
  double status_interval_s = 1.0;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("camchain", &camchain, "Kalibr camchain of the rig, attached to the log");
    v.Field("imu_calibration", &imu_calibration, "Kalibr IMU file (\"\": none)");
    v.Section("cameras", "capture", [&](auto& s) { cameras.VisitFields(s); });
    v.Section("trigger", "camera trigger", [&](auto& s) { trigger.VisitFields(s); });
    v.Section("imu", "flight-controller / MCU serial link", [&](auto& s) { imu.VisitFields(s); });
    v.Section("sets", "frame-set assembly", [&](auto& s) { sets.VisitFields(s); });
    v.Section("writer", "log writing", [&](auto& s) { writer.VisitFields(s); });
    v.Section("replay", "fake cameras (cameras.source / trigger.source replay)", [&](auto& s) { replay.VisitFields(s); });
    v.Field("status_interval_s", &status_interval_s, "status line period, s");
  }
  Status Validate() const;
  // Relative paths set in the file (camchain, imu_calibration, replay.log) taken against `dir`
  // (the defaults stay relative to the working folder).
  void ResolvePaths(const std::string& dir);
};

// Loads record.yaml (paths resolved against its folder) and validates it.
Result<RecordOptions> LoadRecordOptions(const std::string& path);

// The rig the options name: camchain + imu_calibration, or (camchain "" with the replay cameras)
// the replay log's own.
Result<Rig> LoadRecordRig(const RecordOptions& options);

// The sources a RecordOptions names, opened (tests may build their own).
struct RecordSources {
  std::unique_ptr<ReplayRig> replay;  // Owner of the replay faces, when used.
  std::unique_ptr<CameraSource> cameras;
  std::unique_ptr<TriggerSource> trigger;  // Null with trigger.source serial.
  std::unique_ptr<SerialPort> imu_port;    // The serial IMU link (null without one).
  std::unique_ptr<ImuSource> imu;          // Or an IMU of decoded samples (the replay's).
};
Result<RecordSources> OpenRecordSources(const RecordOptions& options);

struct RecordStatus {
  double elapsed_s = 0;
  std::vector<double> fps;          // Per camera, since the last status.
  double imu_hz = 0;
  // Since the start: camera frames lost (sequence gaps), sets flagged (incomplete or ambiguous),
  // sets and IMU samples the writer dropped, IMU samples lost on the link (sequence gaps).
  uint64_t lost_frames = 0, flagged_sets = 0, writer_drops = 0, imu_lost = 0;
  size_t queue_bytes = 0;
  double write_mb_s = 0;
  double disk_free_gb = -1;
  std::vector<std::string> warnings;  // New since the last status (a camera silent, IMU gap, bad packets).
  std::string ToLine() const;
  // The figures alone (no clock, no warnings): what the live status line shows of capture.
  std::string Figures() const;
};

struct RecordSummary {
  double duration_s = 0;
  uint64_t trigger_edges = 0, missed_triggers = 0;
  uint64_t sets = 0, complete = 0, incomplete = 0, ambiguous = 0, orphan_frames = 0;
  uint64_t sets_written = 0, sets_dropped = 0;       // Writer: written, dropped (queue full or stopped).
  std::vector<uint64_t> frames, frames_dropped, error_frames;  // Per camera.
  uint64_t imu_samples = 0, imu_written = 0, imu_dropped = 0;
  uint64_t imu_lost = 0, imu_link_frames_lost = 0;  // Samples missing (device-time gaps); frames missing (sequence).
  uint64_t imu_crc_errors = 0, imu_bytes_skipped = 0;
  double imu_rate_hz = 0, clock_drift_ppm = 0;
  bool imu_configured = false;
  std::vector<std::string> flagged;   // "t=..ns count=..: cameras 2 missing" (first 1000).
  std::vector<std::string> files;
  std::string stopped;                // Why the recording ended early ("" for duration / signal).
  std::map<std::string, std::string> ToMetadata() const;
  std::string ToText() const;
};

class RecordWriter;

struct RecordRun {
  std::string out;                    // FLIGHT.mcap ("": nothing written, for a live pipeline that only consumes).
  double duration_s = 0;              // 0: until *stop.
  const std::atomic<bool>* stop = nullptr;
  std::function<void(const RecordStatus&)> on_status;
  // A live pipeline's taps (omni live --config): every assembled set and every IMU sample goes
  // here as well (called from the recorder's threads; they must not block), the set before the
  // writer gets its copy.
  std::function<void(std::shared_ptr<const formats::FrameSet>)> on_frame_set;
  std::function<void(const formats::ImuSample&)> on_imu;
  // Once the writer is started (null without `out`): a live pipeline writes its results into the
  // recording through it (RecordWriter::PushResult).
  std::function<void(RecordWriter*)> on_writer;
  // After capture stopped and the last set went to on_frame_set, before the log is closed: a live
  // pipeline finishes its queues here, so that its last results make it into the file.
  std::function<void()> before_close;
};

// Records until the duration, *stop, or a failure that ends it early (disk watchdog, writer or
// source error: summary.stopped says which; the files hold everything up to that point).
// Errors: nothing could be started, or the last file could not be closed (its .partial holds the
// data; `omni recover` rebuilds it).
Result<RecordSummary> Record(const RecordOptions& options, const Rig& rig, RecordSources sources, const RecordRun& run);

}  // namespace omni::recorder
