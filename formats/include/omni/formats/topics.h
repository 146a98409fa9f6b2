#pragma once
// Every topic an OmniKit log can carry: its ROS 2 type, the frame its data is in, the commands that
// write it and what it holds. docs/reference/topics.md is generated from this table (`omni info
// --topics-reference`), and tests/formats/topics_test.cc checks that the logs the commands write
// carry no topic that is missing here.
#include <string>
#include <string_view>

namespace omni::formats {

struct TopicDoc {
  std::string_view topic;       // "/cam<N>/image_raw": one per camera N.
  std::string_view type;        // ROS 2 type (schema name; ros2msg schema, CDR messages).
  std::string_view frame;       // header.frame_id (-> child_frame_id for odometry).
  std::string_view written_by;  // The commands that write it.
  std::string_view doc;
};

inline constexpr TopicDoc kLogTopics[] = {
    {"/cam<N>/image_raw", "sensor_msgs/msg/Image", "cam<N>", "omni record, sim, import, live --record",
     "mono8 image of camera N; every camera of a frame set carries the trigger's stamp (a set with a camera missing or off is flagged, never merged)"},
    {"/cam<N>/camera_info", "sensor_msgs/msg/CameraInfo", "cam<N>", "every log with images of a pinhole camera (EuRoC, pinhole rigs)",
     "with each image: the pinhole intrinsics (plumb_bob or equidistant); MEI and the wide models have no CameraInfo form and write none"},
    {"/tf_static", "tf2_msgs/msg/TFMessage", "imu -> cam<N>", "every log OmniKit writes",
     "the rig: T_imu_cam of every camera with IMU extrinsics (and imu -> lidar in omni sim --lidar), once, before the log's first message"},
    {"/imu0", "sensor_msgs/msg/Imu", "imu", "omni record, sim, import, live --record",
     "angular velocity (rad/s) and specific force (m/s^2) in the IMU frame, 500 Hz on the reference rig"},
    {"/imu0/time_reference", "sensor_msgs/msg/TimeReference", "", "omni record, live --record",
     "each IMU sample's flight-controller stamp beside the host stamp it was mapped to"},
    {"/mocap/pose", "geometry_msgs/msg/PoseStamped", "world", "omni sim, import (ground truth)",
     "ground truth T_world_imu (motion capture; simulated flights: exact, with --mocap-noise)"},
    {"/mocap/path", "nav_msgs/msg/Path", "world", "omni sim, import (ground truth)", "the ground truth's trajectory so far, re-published as /vio/path is"},
    {"/lidar/points", "sensor_msgs/msg/PointCloud2", "lidar", "omni sim --lidar", "a Mid-360-like scan (x, y, z) every 0.1 s"},
    {"/sim/tracks", "sensor_msgs/msg/PointCloud2", "cam<N>", "omni sim --oracle-tracks",
     "the simulator's exact feature observations per frame set, in the layout of /vio/tracks"},
    {"/vio/odometry", "nav_msgs/msg/Odometry", "world -> imu", "omni vio --out-log, live",
     "the estimate T_world_imu at every frame set (world: gravity-aligned, at the start pose); twist in the imu frame"},
    {"/tf", "tf2_msgs/msg/TFMessage", "world -> imu", "omni vio --out-log, live, depth --out-log",
     "the estimate as the frame tree's world -> imu, beside each /vio/odometry (omni depth: the pose each cloud was fused with)"},
    {"/vio/path", "nav_msgs/msg/Path", "world", "omni vio --out-log, live",
     "the estimate's trajectory so far, re-published as it grows (at most 1 Hz, then every 5% of growth) and whole at the log's end"},
    {"/vio/bias/gyro", "geometry_msgs/msg/Vector3Stamped", "imu", "omni vio --out-log, live", "the estimator's gyroscope bias (rad/s) at every frame set"},
    {"/vio/bias/accel", "geometry_msgs/msg/Vector3Stamped", "imu", "omni vio --out-log, live", "the estimator's accelerometer bias (m/s^2) at every frame set"},
    {"/vio/odometry_imu", "nav_msgs/msg/Odometry", "world -> imu", "omni vio --out-log, live", "the estimate propagated at the IMU rate"},
    {"/vio/tracks", "sensor_msgs/msg/PointCloud2", "cam<N>", "omni vio --out-log, live",
     "every frame's features: x, y, z the unit bearing in its camera, u, v its raw-image pixel, id, age, camera"},
    {"/vio/landmarks", "sensor_msgs/msg/PointCloud2", "world", "omni vio --out-log", "the sliding window's landmarks at each keyframe (field camera)"},
    {"/depth/points", "sensor_msgs/msg/PointCloud2", "imu", "omni depth --out-log, live", "each frame set's depth points in the body (IMU) frame (field pair)"},
    {"/map/points", "sensor_msgs/msg/PointCloud2", "world", "omni live --map-interval, depth --out-log with --out-cloud",
     "the fused world cloud as it grows (omni depth: once, at the end)"},
    {"/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "-", "omni record, live",
     "once a second: the recorder's frame sets, drops and queue depths; live's frames, drops and latencies (Foxglove's Diagnostics panel)"},
};

// Topics only a live view carries (omni record --view, live --view), never a log.
inline constexpr TopicDoc kStreamOnlyTopics[] = {
    {"/cam<N>/image_raw/compressed", "sensor_msgs/msg/CompressedImage", "cam<N>", "omni record --view, live --view",
     "JPEG previews of camera N at a reduced rate and size (--view-preview-hz, --view-preview-width); the log keeps the full images"},
};

// The entry of a topic as it appears in a log ("/cam2/image_raw" -> "/cam<N>/image_raw"), or null.
inline const TopicDoc* FindTopicDoc(std::string_view topic) {
  for (const TopicDoc& d : kLogTopics) {
    if (d.topic == topic) return &d;
  }
  constexpr std::string_view cam = "/cam";
  for (const TopicDoc& d : kLogTopics) {  // "/cam<N>/...": one per camera.
    const std::string_view pattern = d.topic;
    if (pattern.substr(0, 7) != "/cam<N>") continue;
    const std::string_view suffix = pattern.substr(7);
    if (topic.substr(0, cam.size()) == cam && topic.size() > cam.size() + suffix.size() && topic.substr(topic.size() - suffix.size()) == suffix) {
      const std::string_view n = topic.substr(cam.size(), topic.size() - cam.size() - suffix.size());
      if (n.find_first_not_of("0123456789") == std::string_view::npos) return &d;
    }
  }
  return nullptr;
}

// docs/reference/topics.md's table.
inline std::string TopicsMarkdown() {
  const auto table = [](const auto& topics) {
    std::string s = "| topic | type | frame | written by | holds |\n|---|---|---|---|---|\n";
    for (const TopicDoc& d : topics) {
      s += "| `" + std::string(d.topic) + "` | `" + std::string(d.type) + "` | " + (d.frame.empty() ? "-" : "`" + std::string(d.frame) + "`") + " | " +
           std::string(d.written_by) + " | " + std::string(d.doc) + " |\n";
    }
    return s;
  };
  return table(kLogTopics) + "\nA live view (`--view`, Foxglove WebSocket) streams the topics above that its command writes, and:\n\n" +
         table(kStreamOnlyTopics);
}

}  // namespace omni::formats
