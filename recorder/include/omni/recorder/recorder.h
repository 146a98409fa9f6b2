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

#include "omni/core/enum_names.h"
#include "omni/core/rig.h"
#include "omni/core/status.h"
#include "omni/formats/ros2_messages.h"
#include "omni/recorder/frame_sets.h"
#include "omni/recorder/gpio_trigger.h"
#include "omni/recorder/imu_link.h"
#include "omni/recorder/record_writer.h"
#include "omni/recorder/replay_rig.h"
#include "omni/recorder/serial.h"
#include "omni/recorder/sources.h"
#include "omni/recorder/v4l2_camera.h"

namespace omni::recorder {

// record.yaml (every field: `omni record --dump-config`): each section is its component's own
// options struct (defaults and units written once, there), with the sources as enums.
enum class CameraSourceKind { kV4l2, kReplay };
inline constexpr EnumName<CameraSourceKind> kCameraSourceNames[] = {{CameraSourceKind::kV4l2, "v4l2"}, {CameraSourceKind::kReplay, "replay"}};
enum class TriggerSourceKind { kGpioOut, kGpioIn, kSerial, kReplay };
inline constexpr EnumName<TriggerSourceKind> kTriggerSourceNames[] = {{TriggerSourceKind::kGpioOut, "gpio-out"},
                                                                      {TriggerSourceKind::kGpioIn, "gpio-in"},
                                                                      {TriggerSourceKind::kSerial, "serial"},
                                                                      {TriggerSourceKind::kReplay, "replay"}};
enum class ImuSourceKind { kSerial, kReplay };
inline constexpr EnumName<ImuSourceKind> kImuSourceNames[] = {{ImuSourceKind::kSerial, "serial"}, {ImuSourceKind::kReplay, "replay"}};
inline constexpr EnumName<LinkProtocol> kLinkProtocolNames[] = {{LinkProtocol::kMavlink, "mavlink"}, {LinkProtocol::kOmnikit, "omnikit"}};

struct RecordOptions {
  std::string camchain = "hw/omninxt/fisheye_cams.yaml";  // Kalibr camchain of the rig (relative to the config file).
  std::string imu_calibration = "hw/omninxt/imu.yaml";    // Kalibr IMU noise file ("" for none).
  struct Cameras {
    CameraSourceKind source = CameraSourceKind::kV4l2;
    V4L2CameraOptions v4l2;  // The v4l2 source's devices and settings.
    template <typename V>
    void VisitFields(V& v) {
      v.Enum("source", &source, kCameraSourceNames, "v4l2 or replay (frames served from replay.log)");
      v4l2.VisitFields(v);
    }
  } cameras;
  struct Trigger {
    TriggerSourceKind source = TriggerSourceKind::kGpioOut;  // serial: the MCU's trigger packets on imu.port.
    GpioTriggerOptions gpio;                                 // The line (gpio-out / gpio-in; the mode follows the source) and the rate of every source.
    template <typename V>
    void VisitFields(V& v) {
      v.Enum("source", &source, kTriggerSourceNames,
             "gpio-out (drive the line), gpio-in (stamp an external trigger), serial (MCU packets on imu.port) or replay");
      gpio.VisitFields(v);
    }
  } trigger;
  struct Imu {
    ImuSourceKind source = ImuSourceKind::kSerial;  // serial (a flight controller / MCU on port) or replay (the replay log's IMU).
    std::string port;                               // "" records without an IMU.
    int baud = 921600;
    LinkProtocol protocol = LinkProtocol::kMavlink;  // mavlink (PX4 HIGHRES_IMU + TIMESYNC) or omnikit (firmware/).
    double timesync_hz = 10.0;
    double rate_hz = 500.0;  // Expected, for the gap warning.
    template <typename V>
    void VisitFields(V& v) {
      v.Enum("source", &source, kImuSourceNames, "serial (the flight controller / MCU on port) or replay (replay.log's IMU, with the replay cameras)");
      v.Field("port", &port, "serial port of the flight controller / MCU (\"\": no IMU)");
      v.Field("baud", &baud, "baud rate");
      v.Enum("protocol", &protocol, kLinkProtocolNames, "mavlink or omnikit");
      v.Field("timesync_hz", &timesync_hz, "MAVLink TIMESYNC requests per second (0: none)");
      v.Field("rate_hz", &rate_hz, "expected IMU rate, Hz (gaps of 10 periods are reported)");
    }
    Status Validate() const;
  } imu;
  AssemblerOptions sets;       // num_cameras: the camera source's.
  RecordWriterOptions writer;  // path: the command's --out.
  ReplayRigOptions replay;     // rate_hz and latency_ms: the trigger's and the sets'.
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
  // The components' options with what they take from the other sections.
  ReplayRigOptions ReplayOptions() const;  // The replay rig at the trigger's rate, with the sets' latencies.
  GpioTriggerOptions GpioOptions() const;  // The mode from trigger.source.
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
  std::vector<double> fps;  // Per camera, since the last status.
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
  // As diagnostic_msgs/DiagnosticArray (/diagnostics in the recording and the view): WARN with
  // the warnings as its message, the figures as key-values.
  formats::ros2::DiagnosticArray ToDiagnostics(int64_t t_ns) const;
};

struct RecordSummary {
  double duration_s = 0;
  uint64_t trigger_edges = 0, missed_triggers = 0;
  uint64_t sets = 0, complete = 0, incomplete = 0, ambiguous = 0, orphan_frames = 0;
  uint64_t sets_written = 0, sets_dropped = 0;                 // Writer: written, dropped (queue full or stopped).
  std::vector<uint64_t> frames, frames_dropped, error_frames;  // Per camera.
  uint64_t imu_samples = 0, imu_written = 0, imu_dropped = 0;
  uint64_t imu_lost = 0, imu_link_frames_lost = 0;  // Samples missing (device-time gaps); frames missing (sequence).
  uint64_t imu_crc_errors = 0, imu_bytes_skipped = 0;
  double imu_rate_hz = 0, clock_drift_ppm = 0;
  bool imu_configured = false;
  std::vector<std::string> flagged;  // "t=..ns count=..: cameras 2 missing" (first 1000).
  std::vector<std::string> files;
  std::string stopped;  // Why the recording ended early ("" for duration / signal).
  std::map<std::string, std::string> ToMetadata() const;
  std::string ToText() const;
};

class RecordWriter;

struct RecordRun {
  std::string out;        // FLIGHT.mcap ("": nothing written, for a live pipeline that only consumes).
  double duration_s = 0;  // 0: until *stop.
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
