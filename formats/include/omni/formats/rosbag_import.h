#pragma once
// `omni import rosbag`: ROS 1 bags (one or several, in order; `rosbag record --split` pieces) into
// an OmniKit log. Camera topics come from the camchain's `rostopic` fields (as Kalibr writes them;
// `<topic>/compressed` is found too) unless given; images (sensor_msgs/Image or CompressedImage:
// JPEG, PNG) are decoded to mono8 and grouped into frame sets by header stamp (images within
// `set_tolerance_s` of each other form one set; a set some camera lacks is written and counted as
// incomplete, as the recorder does); sensor_msgs/Imu and the pose topics (PoseStamped,
// PoseWithCovarianceStamped, Odometry, TransformStamped) are copied with their header stamps. The
// output is in time order; the bags' connections (type, md5sum, message definition) are kept in
// the log's "ros1_connections" metadata.

#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::formats {

struct RosbagImportOptions {
  std::vector<std::string> bags;           // ROS 1 bag files, read in this order.
  std::string calib_path;                  // Kalibr camchain(-imucam) (or any calibration OmniKit loads).
  std::string imu_path;                    // Kalibr IMU noise file (optional).
  std::vector<std::string> camera_topics;  // One per camera of the calibration; empty: their rostopic fields.
  std::string imu_topic;                   // Empty: the bag's only sensor_msgs/Imu topic (none: no IMU, a warning).
  std::vector<std::string> pose_topics;    // Empty: every pose-type topic of the bag.
  double set_tolerance_s = 0.005;          // Image stamps closer than this are one frame set.
  LogWriterOptions log;
  Status Validate() const;
};

struct RosbagImportSummary {
  int cameras = 0;
  std::vector<std::string> camera_topics;  // As resolved.
  std::string imu_topic;
  uint64_t frame_sets = 0;
  uint64_t incomplete_frame_sets = 0;  // A set some camera lacks.
  uint64_t spread_frame_sets = 0;      // Sets whose images' stamps differ (within the tolerance).
  double max_spread_ms = 0;
  uint64_t images = 0, imu_samples = 0, poses = 0;
  uint64_t undecodable = 0;  // Messages skipped because they did not decode (each in warnings).
  uint64_t bytes_lost = 0;   // Cut-off bag tails.
  std::vector<std::string> warnings;
  // Every topic of the bags that the log does not carry as it was: "topic (type): why".
  std::vector<std::string> dropped;    // Not imported.
  std::vector<std::string> converted;  // Imported as another type (a pose of an Odometry, ...).
  std::string ToText() const;
};

Result<RosbagImportSummary> ImportRosbag(const RosbagImportOptions& options, const std::string& out_log);

}  // namespace omni::formats
