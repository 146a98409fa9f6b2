#pragma once
// The target detections of a whole recording, per camera and frame set, and their cache file:
// detecting is the slow stage of a calibration, so a rerun with other calibration options reads
// the detections back instead (the file records the log, its size and modification time, the
// target and the detector options, and is used only while all of them match).

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "omni/calibration/detector.h"
#include "omni/calibration/target.h"
#include "omni/core/camera.h"
#include "omni/core/status.h"

namespace omni::calibration {

// Summary()'s advice on what to record more of: a camera that saw the target in fewer frame sets
// than kAdviseMinViews (the intrinsics want ~20 spread views after the view selection), or whose
// corners reached less than kAdviseMinCoverage of the kCoverageGrid x kCoverageGrid cells of its image.
inline constexpr int kCoverageGrid = 8;
inline constexpr int kAdviseMinViews = 40;
inline constexpr double kAdviseMinCoverage = 0.3;

struct RecordingDetections {
  std::string log;        // The log's path as given.
  uint64_t log_size = 0;  // Bytes, and modification time (ns): the cache key with the below.
  int64_t log_mtime_ns = 0;
  std::string target;                                 // CalibrationTarget::Summary().
  std::string detector;                               // The detector options that mattered, as text.
  std::vector<int> cameras;                           // Rig indices detected on.
  std::vector<int> widths, heights;                   // Per entry of `cameras`.
  std::vector<int64_t> t_ns;                          // Frame-set stamps.
  std::vector<std::vector<TargetObservation>> views;  // [camera entry][frame set].
  int frame_sets_without_image = 0;                   // Sets where a camera's image was missing (not detected).

  // Index into `cameras` of rig camera `camera`, or -1.
  int Entry(int camera) const;
  // "cam0: 812 of 1201 frame sets (93 tags ...)".
  std::string Summary() const;
  Status Save(const std::string& path) const;
  static Result<RecordingDetections> Load(const std::string& path);
};

struct DetectOptions {
  DetectorOptions detector;
  std::vector<int> cameras;  // Empty: every camera of the log's rig.
  int every_nth = 1;         // Detect on every n-th frame set (1: all).
  int threads = 0;           // 0: hardware concurrency.
  // Called now and then with the frame sets done and the total.
  std::function<void(int64_t done, int64_t total)> progress;
  Status Validate() const;
};

// The detector options as the cache records them.
std::string DescribeDetector(const DetectorOptions& o);

// Detects the target in every camera image of the log. A camera the log's rig does not have is
// an error naming it; frame sets missing an image are counted.
Result<RecordingDetections> DetectInLog(const std::string& log, const CalibrationTarget& target, const DetectOptions& options);

// The detections refined again in undistorted views through each camera's model (detector.h:
// RefineCornersUndistorted), and the tags the first pass missed looked for where the model puts
// them (DetectTagsThroughModel), reading the log's images again; `every_nth` and `threads` as the
// detection used.
Result<RecordingDetections> RefineDetectionsInLog(const std::string& log, const CalibrationTarget& target, const RecordingDetections& detections,
                                                  const std::vector<const CameraModel*>& models, int every_nth, int threads,
                                                  const std::function<void(int64_t done, int64_t total)>& progress = {});

// Leaves out, in every view of every camera entry, the corners farther than max(min_px, 6 x the
// camera's median corner error) from where its model and the view's own target pose
// (EstimateTargetPose) put them: junctions the detector lost (seen 4 px off on grazing views at
// the image's border), which would otherwise weigh in every later stage. Views too small for a
// pose are left as they are. Returns the number left out per camera entry.
std::vector<int> LeaveOutOutlierCorners(const CalibrationTarget& target, const std::vector<const CameraModel*>& models, RecordingDetections* detections,
                                        double min_px = 1.0, int threads = 2);

// The cached detections at `cache` when they were made from this log (same size and time), target
// and detector options; otherwise kNotFound saying what differs.
Result<RecordingDetections> LoadMatchingDetections(const std::string& cache, const std::string& log, const CalibrationTarget& target,
                                                   const DetectOptions& options);

}  // namespace omni::calibration
