#pragma once
// `omni eval ate` / `omni eval rpe` / `omni eval table` as library calls: load, associate, align,
// compute, and write the JSON, the HTML report and the cross-run table.

#include <string>
#include <vector>

#include "omni/evaluation/trajectory_metrics.h"

namespace omni::evaluation {

// A trajectory file (TUM, EuRoC ground-truth CSV, motion-capture CSV: detected by content) or a
// pose / odometry topic of an OmniKit log (paths ending in .mcap; `topic` names it).
Result<std::vector<StampedPose>> LoadTrajectory(const std::string& path, const std::string& topic);

struct TrajectoryEvalOptions {
  AssociationOptions association;
  Alignment alignment = Alignment::kSE3;
  int n_to_align = -1;                 // Align on the first N pairs only (<= 0: all).
  bool relative = false;               // RPE instead of APE.
  double delta = 1.0;                  // RPE step.
  DeltaUnit delta_unit = DeltaUnit::kMeters;
  std::vector<double> drift_lengths_m;  // Travelled-distance segments (empty: 10..50% of the path).
  std::string sequence;                // Names for the results table.
  std::string method;
  std::string ref_path, est_path;      // For the record in the JSON.
};

struct TrajectoryEvalResult {
  TrajectoryEvalOptions options;
  size_t n = 0;                   // Pairs (APE) or pose pairs (RPE).
  AlignmentResult alignment;
  double length_m = 0;            // Path length of the associated reference.
  ErrorStatistics translation, rotation_deg, full;
  TrajectoryErrors errors;
  std::vector<DriftSegment> drift;
  Association aligned;            // Reference and aligned estimate, for plots.

  // {"n", "align", "scale", "T_ref_est", "length_m", "translation": {...}, "rotation_deg": {...},
  //  "full": {...}, ...}; RPE adds "delta" and "delta_unit".
  std::string ToJson() const;
  std::string ToText() const;
  // Self-contained HTML: top view (estimate vs reference), error over time, histogram.
  std::string ToHtml() const;
};

Result<TrajectoryEvalResult> EvaluateTrajectory(const std::vector<StampedPose>& ref, const std::vector<StampedPose>& est,
                                                const TrajectoryEvalOptions& options);

// The table across runs (like the seed paper's): sequence, method, metric, RMSE, length, pairs.
// Inputs are result JSONs of eval ate / rpe. Errors name the file and the missing key.
Result<std::string> ResultsTable(const std::vector<std::string>& json_paths, bool csv);

// The alignment (T_ref_est, scale) of an `omni eval ate --json` result.
Result<AlignmentResult> ReadAlignmentJson(const std::string& path);

}  // namespace omni::evaluation
