#pragma once
// The batch driver of Omni-VINS: feeds a log's IMU samples and frame sets to the front end and the
// estimator in time order and writes the trajectory (TUM) and an output log.
#include <functional>
#include <string>
#include <vector>

#include "omni/formats/log.h"
#include "omni/vio/estimator.h"
#include "omni/vio/frontend.h"

namespace omni::vio {

// What a VIO YAML file holds.
struct VioConfig {
  FrontendOptions frontend;
  EstimatorOptions estimator;
  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Section("frontend", "feature tracking on the cylindrical virtual cameras", [&](auto& s) { frontend.VisitFields(s); });
    v.Section("estimator", "sliding-window optimization", [&](auto& s) { estimator.VisitFields(s); });
  }
};

struct BatchVioOptions {
  std::string log_path;
  // A Kalibr camchain to use instead of the log's camera calibration (the same cameras and
  // resolutions; the IMU noise stays the log's): reprocessing with a new calibration.
  std::string camchain;
  // A Kalibr IMU noise file to use instead of the log's (a log imported without one has none).
  std::string imu;
  std::vector<int> cameras;  // Rig indices; empty: all.
  double start_s = 0;        // Skip this much of the log (from its first message), s.
  std::string out_tum;       // T_world_imu at every frame (TUM).
  std::string out_log;       // /vio/odometry (frame rate), /vio/odometry_imu (IMU rate), /vio/landmarks, /vio/tracks (features).
  // The log's rig with the online calibration's estimate (Kalibr camchain; needs
  // estimator.estimate_extrinsics and/or estimate_time_offset).
  std::string out_camchain;
  VioConfig config;
  // The simulator's exact observations (/sim/tracks, omni sim --oracle-tracks) in place of the
  // tracker: what the estimator gives with perfect features.
  bool oracle_tracks = false;
  // White noise on the oracle's observations, tracking-image px per axis (Frontend::WithNoise), and
  // its seed: the estimator with an unbiased tracker of that accuracy. Needs oracle_tracks.
  double oracle_noise_px = 0;
  uint64_t oracle_seed = 1;
  bool allow_damaged = false;  // Process a damaged log (formats::CheckLogIntact) instead of refusing it.
  bool strict = false;         // A message that does not decode ends the run (default: skipped, counted); so does a rig whose T_cn_cnm1 contradicts T_cam_imu
                               // (default: a warning).
  std::function<void(int64_t done_ns, int64_t span_ns, const std::string& detail)> progress;
};

struct BatchVioSummary {
  int frames = 0, keyframes = 0, estimated = 0;
  std::vector<int> cameras;
  std::vector<double> mean_tracks;  // Per camera, features per frame.
  double mean_cross = 0;            // Cross-camera matches per keyframe.
  // Tracks the front end dropped: at the forward-backward check, at a keyframe's re-alignment to
  // their first appearance, by RANSAC.
  int64_t rejected_fb = 0, rejected_refine = 0, rejected_ransac = 0;
  bool started_moving = false;  // The initialization found the rig in motion.
  int failures = 0;
  std::vector<std::string> failure_messages;  // "t = 12.35 s: speed ..." (first few).
  int imu_gaps = 0, frame_gaps = 0;           // Gaps > 3 samples / > 1.5 frame periods.
  double frontend_ms = 0, solve_ms = 0;       // Means per frame / per keyframe.
  double preintegration_ms = 0;               // Mean per frame.
  double mean_iterations = 0;
  double wall_s = 0, log_span_s = 0;  // Real-time factor = log_span_s / wall_s.
  // The online calibration (estimate_extrinsics / estimate_time_offset) at the end of the run.
  bool extrinsics_estimated = false, time_offset_estimated = false;
  VioCalibration calibration;
  std::vector<double> extrinsic_change_m, extrinsic_change_deg;  // Per camera, from the rig's calibration.
  formats::SkippedMessages skipped;                              // Messages of the log that did not decode.
  std::string BriefReport() const;
};

Result<BatchVioSummary> RunBatchVio(const BatchVioOptions& options);

// A frame set's tracked features (`cameras`: the rig indices of frame.cameras) as one
// sensor_msgs/PointCloud2 on `topic`: x, y, z the unit bearing in its camera's frame, u, v its pixel
// in that camera's raw image (NaN outside the model's domain), id, age (frames tracked), camera.
// A frame's estimate into a results log: /vio/odometry (with /tf and /vio/path) and the IMU
// biases (/vio/bias/gyro, /vio/bias/accel). omni vio and omni live write it alike.
Status WriteFrameState(formats::LogWriter* log, const NavState& s);
Status WriteTracks(formats::LogWriter* log, const std::string& topic, const FrontendFrame& frame, const Rig& rig, const std::vector<int>& cameras);

// `rig` with the selected cameras' T_cam_imu (and T_cn_cnm1, where given, to match) and every
// camera's timeshift_cam_imu replaced by the summary's estimate.
Rig CalibratedRig(const Rig& rig, const BatchVioSummary& summary);

}  // namespace omni::vio
