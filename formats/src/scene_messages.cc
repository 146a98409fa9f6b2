#include "omni/formats/scene_messages.h"

#include <algorithm>

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace omni::formats {

std::string CameraFrame(int cam) { return "cam" + std::to_string(cam); }
std::string CameraInfoTopic(int cam) { return "/cam" + std::to_string(cam) + "/camera_info"; }

ros2::Pose ToRosPose(const SE3& T) {
  ros2::Pose p;
  p.position = {T.translation().x(), T.translation().y(), T.translation().z()};
  p.orientation = {T.so3().x(), T.so3().y(), T.so3().z(), T.so3().w()};
  return p;
}

ros2::Transform ToRosTransform(const SE3& T) {
  ros2::Transform t;
  t.translation = {T.translation().x(), T.translation().y(), T.translation().z()};
  t.rotation = {T.so3().x(), T.so3().y(), T.so3().z(), T.so3().w()};
  return t;
}

ros2::TransformStamped MakeTransform(int64_t t_ns, const std::string& parent, const std::string& child, const SE3& T_parent_child) {
  ros2::TransformStamped t;
  t.header.stamp = ros2::TimeFromNs(t_ns);
  t.header.frame_id = parent;
  t.child_frame_id = child;
  t.transform = ToRosTransform(T_parent_child);
  return t;
}

ros2::TFMessage RigStaticTransforms(const Rig& rig, int64_t t_ns) {
  ros2::TFMessage tf;
  for (int c = 0; c < rig.num_cameras(); ++c) {
    const auto& T_cam_imu = rig.cameras[c].T_cam_imu;
    if (T_cam_imu) tf.transforms.push_back(MakeTransform(t_ns, kImuFrame, CameraFrame(c), T_cam_imu->Inverse()));
  }
  return tf;
}

std::optional<ros2::CameraInfo> CameraInfoFor(const CameraModel& model, int64_t t_ns, const std::string& frame_id) {
  const bool radtan = model.type() == CameraModelType::kPinholeRadtan;
  if (!radtan && model.type() != CameraModelType::kPinholeEquidistant) return std::nullopt;
  const Eigen::VectorXd& q = model.params();  // fu fv pu pv, then 4 distortion coefficients.
  ros2::CameraInfo info;
  info.header.stamp = ros2::TimeFromNs(t_ns);
  info.header.frame_id = frame_id;
  info.width = static_cast<uint32_t>(model.width());
  info.height = static_cast<uint32_t>(model.height());
  info.distortion_model = radtan ? "plumb_bob" : "equidistant";
  info.d = {q[4], q[5], q[6], q[7]};
  if (radtan) info.d.push_back(0.0);  // plumb_bob: k1 k2 p1 p2 k3.
  info.k = {q[0], 0, q[2], 0, q[1], q[3], 0, 0, 1};
  info.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  info.p = {q[0], 0, q[2], 0, 0, q[1], q[3], 0, 0, 0, 1, 0};
  return info;
}

ros2::DiagnosticArray Diagnostics(int64_t t_ns, const std::string& name, const std::vector<std::string>& warnings, std::vector<ros2::KeyValue> values) {
  ros2::DiagnosticArray d;
  d.header.stamp = ros2::TimeFromNs(t_ns);
  ros2::DiagnosticStatus s;
  s.name = name;
  s.hardware_id = "omnikit";
  s.level = warnings.empty() ? ros2::DiagnosticStatus::kOk : ros2::DiagnosticStatus::kWarn;
  s.message = warnings.empty() ? "ok" : fmt::format("{}", fmt::join(warnings, "; "));
  s.values = std::move(values);
  d.status.push_back(std::move(s));
  return d;
}

PathBuilder::PathBuilder(std::string frame_id, int64_t min_period_ns, double growth) : min_period_ns_(min_period_ns), growth_(growth) {
  msg_.header.frame_id = std::move(frame_id);
}

bool PathBuilder::Add(int64_t t_ns, const SE3& T) {
  ros2::PoseStamped p;
  p.header.stamp = ros2::TimeFromNs(t_ns);
  p.header.frame_id = msg_.header.frame_id;
  p.pose = ToRosPose(T);
  msg_.poses.push_back(std::move(p));
  if (published_ == 0) return msg_.poses.size() == 1 || t_ns - last_publish_ns_ >= min_period_ns_;
  const size_t grown = std::max<size_t>(1, static_cast<size_t>(growth_ * static_cast<double>(published_)));
  return t_ns - last_publish_ns_ >= min_period_ns_ && msg_.poses.size() >= published_ + grown;
}

const ros2::Path& PathBuilder::Message() {
  msg_.header.stamp = msg_.poses.empty() ? ros2::Time{} : msg_.poses.back().header.stamp;
  published_ = msg_.poses.size();
  last_publish_ns_ = last_t_ns();
  return msg_;
}

}  // namespace omni::formats
