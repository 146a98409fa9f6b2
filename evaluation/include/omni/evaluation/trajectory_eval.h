#pragma once
// `omni eval ate` / `omni eval rpe` / `omni eval table` as library calls: load, associate, align,
// compute, and write the JSON, the HTML report and the cross-run table.

#include <string>
#include <vector>

#include "omni/evaluation/trajectory_metrics.h"
#include "omni/formats/trajectory_io.h"

namespace omni::evaluation {

struct LoadedTrajectory {
  std::vector<StampedPose> poses;  // In file order (as evo keeps them).
  formats::TrajectoryFileInfo info;
  std::vector<std::string> warnings;  // info's findings, naming the file.
};

// Where a trajectory comes from besides its path: a topic of a log or bag, tf frames, KITTI times.
struct TrajectorySource {
  std::string topic;        // Pose / odometry / transform topic of a log or bag ("/tf" for tf).
  std::string frame;        // tf: the parent frame (--ref-frame); "" = any.
  std::string child_frame;  // tf: the child frame (--child-frame); required for tf topics.
  std::string kitti_times;  // KITTI pose files: the times file.
  // Whether a tf transform parent -> child is the one asked for.
  bool Names(const std::string& parent, const std::string& child) const { return child == child_frame && (frame.empty() || parent == frame); }
};

// A trajectory file (TUM, EuRoC ground-truth CSV, KITTI with an optional times file, motion-capture
// CSV: detected by content), a pose / odometry topic of an OmniKit log (.mcap), or a topic of a
// ROS 1 bag (.bag: geometry_msgs/PoseStamped, PoseWithCovarianceStamped, TransformStamped,
// nav_msgs/Odometry by header stamp; tf2_msgs/TFMessage on /tf or /tf_static: the transforms from
// `frame` to `child_frame`), as evo_ape bag does.
Result<LoadedTrajectory> LoadTrajectory(const std::string& path, const TrajectorySource& source);
inline Result<LoadedTrajectory> LoadTrajectory(const std::string& path, const std::string& topic, const std::string& kitti_times = "") {
  return LoadTrajectory(path, TrajectorySource{topic, "", "", kitti_times});
}

struct TrajectoryEvalOptions {
  AssociationOptions association;
  Alignment alignment = Alignment::kSE3;
  int n_to_align = -1;    // Align on the first N pairs only (<= 0: all).
  bool relative = false;  // RPE instead of APE.
  double delta = 1.0;     // RPE step.
  DeltaUnit delta_unit = DeltaUnit::kMeters;
  std::vector<double> drift_lengths_m;  // Travelled-distance segments (empty: 10..50% of the path).
  std::string sequence;                 // Names for the results table.
  std::string method;
  std::string ref_path, est_path;     // For the record in the JSON.
  std::vector<std::string> warnings;  // What loading found (repeated stamps, ...): the summary and JSON carry them.
};

struct TrajectoryEvalResult {
  TrajectoryEvalOptions options;
  size_t n = 0;  // Pairs (APE) or pose pairs (RPE).
  AlignmentResult alignment;
  AlignmentCheck alignment_check;  // APE: how well the alignment is determined (its warnings join options.warnings).
  double length_m = 0;             // Path length of the associated reference.
  ErrorStatistics translation, rotation_deg, full;
  TrajectoryErrors errors;
  std::vector<DriftSegment> drift;
  Association aligned;  // Reference and aligned estimate, for plots.

  // {"n", "align", "scale", "T_ref_est", "length_m", "translation": {...}, "rotation_deg": {...},
  //  "full": {...}, "alignment_check": {...}, "warnings": [...]}; RPE adds "delta" and "delta_unit".
  std::string ToJson() const;
  std::string ToText() const;
  // Self-contained HTML: top view (estimate vs reference), error over time, histogram.
  std::string ToHtml() const;
};

// Besides the figures, what makes them likely wrong is said in the result's warnings (text and
// JSON): an alignment its positions do not determine (AlignmentCheck::IllConditioned at
// kIllConditionedDeg, with the alignment to use instead), a residual rotation over
// kImplausibleRotationDeg or a translation error over a quarter of the path and over
// kImplausibleTranslationM (a wrong reference file, or poses of another frame).
inline constexpr double kIllConditionedDeg = 1.0;
inline constexpr double kImplausibleRotationDeg = 30.0;
inline constexpr double kImplausibleTranslationM = 0.05;  // And at least this (a hovering flight's path is no yardstick).
Result<TrajectoryEvalResult> EvaluateTrajectory(const std::vector<StampedPose>& ref, const std::vector<StampedPose>& est, const TrajectoryEvalOptions& options);
// The same on loaded files: their warnings join the options' and two unstamped (KITTI) files
// must hold the same number of poses (evo's kitti mode pairs them by index).
Result<TrajectoryEvalResult> EvaluateTrajectory(const LoadedTrajectory& ref, const LoadedTrajectory& est, TrajectoryEvalOptions options);

// The table across runs (like the seed paper's): sequence, method, metric, RMSE, length, pairs.
// Inputs are result JSONs of eval ate / rpe. Errors name the file and the missing key.
Result<std::string> ResultsTable(const std::vector<std::string>& json_paths, bool csv);

// The alignment (T_ref_est, scale) of an `omni eval ate --json` result; *info (optional) gets
// what the result says of it: the method, the two files and the warnings it carried.
struct AlignmentJsonInfo {
  std::string align, ref, est;
  std::vector<std::string> warnings;
};
Result<AlignmentResult> ReadAlignmentJson(const std::string& path, AlignmentJsonInfo* info = nullptr);

}  // namespace omni::evaluation
