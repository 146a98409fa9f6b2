#pragma once
// The live mode: the batch kernels (vio::VioPipeline, depth::DepthEstimator) fed as data arrives,
// each stage on its own thread with a bounded queue. VIO takes every frame set and every IMU sample
// (only a VIO that falls max_vio_queue_frames behind has new ones dropped, counted); depth takes the newest frame set VIO has posed and drops the ones
// that came while it was busy (counted). VIO's pose goes out as MAVLink ODOMETRY (#331) at frame
// rate and IMU-propagated in between (over UDP or a serial port), depth into a TSDF world cloud.
// Sources: the recorder's (cameras, trigger, IMU: `omni live --config live.yaml`, optionally
// recording the raw data and the results into one log), or a log replayed as if live (at a rate,
// or in lockstep: each frame set processed before the next is read, which reproduces `omni vio`
// exactly).
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/depth/batch_depth.h"
#include "omni/recorder/recorder.h"
#include "omni/vio/batch_vio.h"

namespace omni::live {

struct LiveOptions {
  LiveOptions() {
    depth_config.depth.pixel_step = 2;         // The cloud from every 2nd pixel: TSDF fusion is depth's main cost.
    vio.estimator.estimate_covariance = true;  // For ODOMETRY (on the window's thread, behind the pose).
  }
  // The source: the recorder's sources, or a log played as if live.
  std::optional<recorder::RecordOptions> capture;
  std::string record_out;  // With capture: the raw data and the results into this log ("": none).
  double duration_s = 0;   // Stop after this long (capture: wall time; replay: log time from its start; 0: to the end / *stop).
  // With capture: a frame set waits at most this long for the IMU to reach its stamp (the IMU
  // and the cameras arrive on their own paths); then it is estimated with what there is.
  double imu_wait_ms = 30;
  // VIO's queue: frame sets waiting (IMU samples: 100 per frame set). VIO takes every one unless
  // it falls this far behind (it cannot keep up at all); then new ones are dropped and counted.
  size_t max_vio_queue_frames = 200;  // 10 s at 20 Hz.
  std::string replay_log;
  bool allow_damaged = false;  // Replay a damaged log (formats::CheckLogIntact) instead of refusing it.
  double rate = 1.0;           // Replay speed (1: real time).
  bool lockstep = false;       // Replay without a clock: every stage finishes each frame set before the next.
  std::vector<int> cameras;    // VIO cameras (empty: all).
  vio::VioConfig vio;
  bool depth = true;                // Run Omni-Depth.
  depth::DepthConfig depth_config;  // Its kernel and the TSDF fusion (mapping.tsdf, max_range_m).
  std::string mavlink;              // "udp:HOST:PORT", "serial:PATH:BAUD" or "" (no output).
  double odometry_rate_hz = 50;     // IMU-propagated ODOMETRY between frames (0: frames only).
  // ODOMETRY covariance: the estimator's (vio.estimator.estimate_covariance: the newest optimized
  // keyframe's position, attitude and velocity) when it has one; these standard deviations
  // (diagonal) before the first solve, after a re-initialization, and for the angular rates.
  // PX4 EKF2 uses them unless EKF2_EV_NOISE_MD says otherwise.
  double position_std_m = 0.02, angle_std_rad = 0.01, velocity_std_m_s = 0.05;
  uint8_t sysid = 1, compid = 197;  // MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY.
  std::string out_tum;              // VIO trajectory at every frame (TUM).
  std::string out_cloud;            // World cloud (.ply / .pcd) at the end (and every map_interval_s).
  std::string out_octomap;          // OctoMap (.bt, depth_config.mapping.octomap) at the end (and every map_interval_s).
  // > 0: the map as it grows: every this many seconds the world cloud goes to the results
  // (/map/points, world frame) and the files above are rewritten (each replaced whole, atomically).
  double map_interval_s = 0;
  std::string out_log;  // Results as they come: /vio/odometry (frames), /vio/odometry_imu
                        // (the propagated stream), /depth/points (body frame, fused sets).
  double status_interval_s = 1.0;
  // "[ADDR:]PORT": a Foxglove WebSocket view of the flight (omni::viewer::RigStream): camera
  // previews, IMU, everything the results log gets, /diagnostics each status. "" : none.
  std::string view;
  double view_preview_hz = 4;
  int view_preview_width = 320;
  const std::atomic<bool>* stop = nullptr;
  Status Validate() const;
};

struct LatencyStats {
  uint64_t count = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
};

struct LiveStatus {
  double elapsed_s = 0;
  double vio_hz = 0, depth_hz = 0, odometry_hz = 0;
  LatencyStats vio_latency, depth_latency;  // Since the last status.
  // VIO's stages: tracking a frame set (front end), and a keyframe's window (keyframe stage +
  // solve + marginalization, behind the pose).
  LatencyStats track_latency, window_latency;
  size_t vio_queue = 0;               // Frame sets waiting for VIO.
  uint64_t depth_dropped = 0;         // Since the start.
  std::string capture;                // With capture: the recorder's status (fps, IMU, drops, disk).
  std::vector<std::string> warnings;  // New since the last status: capture faults, IMU gaps, VIO re-initializations.
  double cpu_percent = 0;             // Of one core, since the last status.
  double rss_mb = 0;
  std::string ToLine() const;
};

struct LiveSummary {
  double wall_s = 0, log_span_s = 0;
  // --view: clients seen, message frames sent, dropped (slow clients or a full queue), previews.
  uint64_t view_connections = 0, view_sent = 0, view_dropped = 0, view_previews = 0;
  uint64_t frame_sets = 0;                    // Read from the source.
  uint64_t vio_frames = 0;                    // Processed by VIO (all but vio_dropped).
  uint64_t vio_dropped = 0, imu_dropped = 0;  // Dropped only with VIO's queue full (max_vio_queue_frames).
  uint64_t vio_estimated = 0;
  uint64_t depth_frames = 0, depth_dropped = 0;
  uint64_t odometry_sent = 0, send_errors = 0;
  uint64_t timesync_replies = 0;  // The flight controller's TIMESYNC requests answered (PX4 maps time_usec with them).
  size_t vio_queue_peak = 0;
  LatencyStats vio_latency, depth_latency;     // Whole run: frame set available -> pose sent / cloud fused.
  LatencyStats track_latency, window_latency;  // Whole run, VIO's stages (see LiveStatus).
  double depth_hz = 0;
  size_t cloud_points = 0;
  size_t octomap_leaves = 0, octomap_occupied = 0;
  uint64_t map_updates = 0;  // Snapshots of the map while running (map_interval_s).
  vio::BatchVioSummary vio;
  uint64_t imu_gaps = 0;                           // Seen by VIO (> 3 IMU periods).
  uint64_t frames_without_imu = 0;                 // Frame sets estimated before the IMU reached their stamp (capture).
  std::optional<recorder::RecordSummary> capture;  // With capture: the recorder's summary.
  std::string ToText() const;
};

// live.yaml: the recorder's sources (record.yaml's fields, `omni record --dump-config`) and, in
// section `live`, the pipeline's files and outputs. Paths are relative to the file.
struct LiveConfigFile {
  recorder::RecordOptions capture;
  std::string vio_config, depth_config;  // YAML files ("": defaults).
  bool depth = true;
  std::string mavlink;
  double odometry_rate_hz = 50;
  double imu_wait_ms = 30;
  double map_interval_s = 0;
  template <typename V>
  void VisitFields(V& v) {
    capture.VisitFields(v);
    v.Section("live", "the live pipeline", [&](auto& s) {
      s.Field("vio_config", &vio_config, "VIO YAML (omni vio --dump-config; \"\": defaults)");
      s.Field("depth_config", &depth_config, "depth YAML (omni depth --dump-config; \"\": the live defaults)");
      s.Field("depth", &depth, "run Omni-Depth");
      s.Field("mavlink", &mavlink, "ODOMETRY out: udp:HOST:PORT or serial:PATH:BAUD (\"\": none)");
      s.Field("odometry_rate_hz", &odometry_rate_hz, "IMU-propagated ODOMETRY between frames, Hz (0: frames only)");
      s.Field("imu_wait_ms", &imu_wait_ms, "a frame set waits this long for the IMU to reach its stamp, ms");
      s.Field("map_interval_s", &map_interval_s,
              "the map as it grows: world cloud to the results (/map/points) and the map files rewritten this often, s (0: at the end)");
    });
  }
  Status Validate() const { return capture.Validate(); }
};
// Loads live.yaml (and the VIO / depth files it names) onto *options.
Status LoadLiveConfig(const std::string& path, LiveOptions* options);

// Runs until the source ends, the duration, or *stop.
Result<LiveSummary> RunLive(const LiveOptions& options, const std::function<void(const LiveStatus&)>& on_status);

}  // namespace omni::live
