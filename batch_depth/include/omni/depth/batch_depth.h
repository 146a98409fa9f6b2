#pragma once
// The batch driver of Omni-Depth: reads a log, runs the kernel on its frame sets, accumulates the
// world cloud and the occupancy map with poses, and writes the outputs.
#include <functional>
#include <string>
#include <vector>

#include "omni/depth/depth_estimator.h"
#include "omni/depth/mapping.h"
#include "omni/formats/log.h"
#include "omni/formats/pointcloud_io.h"

namespace omni::depth {

// What a depth YAML file holds: the kernel's options at the top level plus `mapping`.
struct DepthConfig {
  DepthOptions depth;
  MappingOptions mapping;
  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    depth.VisitFields(v);
    v.Section("mapping", "world cloud and occupancy map", [&](auto& s) { mapping.VisitFields(s); });
  }
};

struct BatchDepthOptions {
  std::string log_path;
  std::string poses_path;                        // A trajectory file (TUM, EuRoC, mocap CSV) of T_world_body; or
  std::string poses_topic;                       // a pose topic in the log (PoseStamped / Odometry).
  std::string out_cloud;                         // World cloud (.ply / .pcd / .las); needs poses.
  formats::PointCloudWriteOptions cloud_format;  // PLY/PCD binary or ascii, PCD binary_compressed.
  std::string octomap_path;                      // OctoMap (.bt); needs poses.
  std::string depth_dir;                         // Per-pair depth maps: DIR/pair_<l>-<r>/<t_ns>.exr.
  std::string out_log;                           // Body-frame clouds as PointCloud2 on /depth/points, per frame set.
  int every = 1;                                 // Process every n-th frame set.
  DepthConfig config;
  bool allow_damaged = false;  // Process a damaged log (formats::CheckLogIntact) instead of refusing it.
  bool strict = false;         // A message that does not decode ends the run (default: skipped, counted); so does a rig whose T_cn_cnm1 contradicts T_cam_imu
                               // (default: a warning).
  // Called after each frame set with the log time reached and the log's span.
  std::function<void(int64_t done_ns, int64_t span_ns)> progress;
};

struct PairSummary {
  std::string name;
  double baseline_m = 0;
  int frames = 0;
  double mean_valid_fraction = 0;
  size_t points = 0;  // Body-frame points over all frames.
};

struct BatchDepthSummary {
  int frame_sets = 0;  // In the log (within the span read).
  int processed = 0;
  int skipped_incomplete = 0;
  int skipped_no_pose = 0;
  std::vector<PairSummary> pairs;
  size_t world_points = 0;
  size_t octomap_leaves = 0, octomap_occupied = 0;
  double mean_remap_ms = 0, mean_disparity_ms = 0, mean_cloud_ms = 0;  // Per pair.
  double mean_frame_ms = 0;                                            // Per frame set (all pairs).
  std::string backend;
  formats::SkippedMessages skipped;  // Messages of the log that did not decode.
  std::string BriefReport() const;
};

Result<BatchDepthSummary> RunBatchDepth(const BatchDepthOptions& options);

}  // namespace omni::depth
