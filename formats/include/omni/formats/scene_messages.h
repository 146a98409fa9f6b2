#pragma once
// The messages that make a log (or a live stream) render in a 3D viewer without set-up (Foxglove,
// Lichtblick, RViz): the rig as static transforms, the estimate as /tf, trajectories as
// nav_msgs/Path and the pinhole cameras' CameraInfo. Frames: docs/reference/frames.md.
//
//   ros2::TFMessage rig_tf = RigStaticTransforms(rig, t_ns);   // imu -> cam0..N-1
//   PathBuilder path("world");
//   if (path.Add(t_ns, T_world_imu)) writer.Write(path.Message());   // decimated re-publishing

#include <optional>
#include <string>
#include <vector>

#include "omni/core/camera.h"
#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/formats/ros2_messages.h"

namespace omni::formats {

inline constexpr const char* kTfTopic = "/tf";
inline constexpr const char* kTfStaticTopic = "/tf_static";
inline constexpr const char* kVioPathTopic = "/vio/path";      // The estimate's trajectory so far.
inline constexpr const char* kMocapPathTopic = "/mocap/path";  // The ground truth's.
inline constexpr const char* kDiagnosticsTopic = "/diagnostics";
inline constexpr const char* kImuFrame = "imu";
inline constexpr const char* kWorldFrame = "world";
std::string CameraFrame(int cam);      // "cam<cam>": the optical frame of camera cam (z forward, x right, y down).
std::string CameraInfoTopic(int cam);  // "/cam<cam>/camera_info".

ros2::Pose ToRosPose(const SE3& T);
ros2::Transform ToRosTransform(const SE3& T);
// One TransformStamped: `child` in `parent` (T_parent_child), stamped t_ns.
ros2::TransformStamped MakeTransform(int64_t t_ns, const std::string& parent, const std::string& child, const SE3& T_parent_child);

// imu -> cam<N> for every camera with IMU extrinsics (T_imu_cam = T_cam_imu^-1); empty when none has.
ros2::TFMessage RigStaticTransforms(const Rig& rig, int64_t t_ns);

// A pinhole camera's sensor_msgs/CameraInfo (pinhole-radtan: "plumb_bob", pinhole-equi:
// "equidistant"); nullopt for models CameraInfo cannot hold (MEI, double sphere, EUCM, cylindrical).
std::optional<ros2::CameraInfo> CameraInfoFor(const CameraModel& model, int64_t t_ns, const std::string& frame_id);

// One component's health (/diagnostics): OK with the message "ok", or WARN with the warnings
// joined by "; ", and its figures as key-values.
ros2::DiagnosticArray Diagnostics(int64_t t_ns, const std::string& name, const std::vector<std::string>& warnings, std::vector<ros2::KeyValue> values);

// A trajectory re-published as nav_msgs/Path while it grows. Every pose is kept; Add says when to
// publish the whole path again: after at least `min_period_ns` of log time and once it has grown
// by `growth` (5%) since the last message, so that a log holds O(N) poses in all its Path messages
// (about 1/growth times N), not O(N^2); Finish says whether poses are left unpublished.
class PathBuilder {
 public:
  explicit PathBuilder(std::string frame_id, int64_t min_period_ns = 1'000'000'000, double growth = 0.05);
  bool Add(int64_t t_ns, const SE3& T_frame_body);
  bool Finish() const { return !msg_.poses.empty() && msg_.poses.size() != published_; }
  // The path so far (stamped with its last pose); marks it published.
  const ros2::Path& Message();
  int64_t last_t_ns() const { return msg_.poses.empty() ? 0 : ros2::TimeToNs(msg_.poses.back().header.stamp); }
  size_t size() const { return msg_.poses.size(); }

 private:
  ros2::Path msg_;
  int64_t min_period_ns_;
  double growth_;
  size_t published_ = 0;
  int64_t last_publish_ns_ = 0;
};

}  // namespace omni::formats
