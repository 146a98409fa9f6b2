#pragma once
// EuRoC / ASL dataset folders (also TUM-VI, same layout) to and from OmniKit logs.
//
// Layout: <dir>/mav0/cam<N>/{data.csv, data/<stamp>.png, sensor.yaml}, mav0/imu0/{data.csv,
// sensor.yaml}, optionally mav0/state_groundtruth_estimate0/data.csv.

#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::formats {

struct EurocImportOptions {
  std::string gt_path;        // Ground truth (TUM or EuRoC CSV); default: the folder's own, if any.
  LogWriterOptions log;       // Chunking and compression of the output.
};

struct EurocImportSummary {
  int cameras = 0;
  uint64_t frame_sets = 0;
  uint64_t incomplete_frame_sets = 0;  // A stamp that some camera lacks.
  uint64_t imu_samples = 0;
  uint64_t gt_poses = 0;
  std::vector<std::string> warnings;  // Listed images whose files are missing, ...
  std::string ToText() const;
};

// Writes a log with /cam<N>/image_raw (mono8 or bgr8 as stored), /imu0, /mocap/pose (ground truth,
// T_world_imu) and the rig (cameras from sensor.yaml, IMU noise from imu0/sensor.yaml).
Result<EurocImportSummary> ImportEuroc(const std::string& dir, const std::string& out_log,
                                       const EurocImportOptions& options = {});

struct EurocExportSummary {
  uint64_t images = 0;
  uint64_t imu_samples = 0;
  uint64_t gt_poses = 0;
};

// Writes the folder layout back: PNG images, data.csv files, sensor.yaml per camera (pinhole
// cameras; every model also goes into mav0/camchain.yaml, Kalibr) and the ground truth from
// /mocap/pose as the 8 pose columns of the EuRoC ground-truth CSV.
Result<EurocExportSummary> ExportEuroc(const std::string& log, const std::string& out_dir);

}  // namespace omni::formats
