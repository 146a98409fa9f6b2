#pragma once
// ROS 2 messages that OmniKit logs carry, with hand-written CDR codecs and their `ros2msg` schema
// texts (the full dependent definitions, as rosbag2 writes them into MCAP files).
//
//   std::string bytes = Encode(imu);             // CDR, with encapsulation header
//   Result<Imu> back = Decode<Imu>(bytes);
//   const MessageType& t = TypeOf<Imu>();        // t.name = "sensor_msgs/msg/Imu", t.schema = ...

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/cdr.h"

namespace omni::formats::ros2 {

struct Time {
  int32_t sec = 0;
  uint32_t nanosec = 0;
};
// Nanoseconds since the epoch of the log's clock <-> builtin_interfaces/Time (nanosec in [0, 1e9)).
Time TimeFromNs(int64_t t_ns);
int64_t TimeToNs(const Time& t);

struct Header {
  Time stamp;
  std::string frame_id;
};
struct Vector3 {
  double x = 0, y = 0, z = 0;
};
struct Point {
  double x = 0, y = 0, z = 0;
};
struct Quaternion {
  double x = 0, y = 0, z = 0, w = 1;
};
struct Pose {
  Point position;
  Quaternion orientation;
};
struct Twist {
  Vector3 linear;
  Vector3 angular;
};
struct PoseWithCovariance {
  Pose pose;
  std::array<double, 36> covariance{};
};
struct TwistWithCovariance {
  Twist twist;
  std::array<double, 36> covariance{};
};

// sensor_msgs/msg/Image
struct Image {
  Header header;
  uint32_t height = 0;
  uint32_t width = 0;
  std::string encoding;  // "mono8", "rgb8", ...
  uint8_t is_bigendian = 0;
  uint32_t step = 0;  // Bytes per row.
  std::vector<uint8_t> data;
};
// sensor_msgs/msg/CompressedImage
struct CompressedImage {
  Header header;
  std::string format;  // "png", "jpeg", ...
  std::vector<uint8_t> data;
};
// sensor_msgs/msg/Imu
struct Imu {
  Header header;
  Quaternion orientation;
  std::array<double, 9> orientation_covariance{};  // [0] = -1: orientation unknown.
  Vector3 angular_velocity;                        // rad/s.
  std::array<double, 9> angular_velocity_covariance{};
  Vector3 linear_acceleration;  // m/s^2.
  std::array<double, 9> linear_acceleration_covariance{};
};
// geometry_msgs/msg/PoseStamped
struct PoseStamped {
  Header header;
  Pose pose;
};
// nav_msgs/msg/Odometry
struct Odometry {
  Header header;
  std::string child_frame_id;
  PoseWithCovariance pose;
  TwistWithCovariance twist;
};
// geometry_msgs/msg/PoseWithCovarianceStamped (e.g. amcl_pose)
struct PoseWithCovarianceStamped {
  Header header;
  PoseWithCovariance pose;
};
struct Transform {
  Vector3 translation;
  Quaternion rotation;
};
// geometry_msgs/msg/TransformStamped: child frame in the header's frame.
struct TransformStamped {
  Header header;
  std::string child_frame_id;
  Transform transform;
};
// tf2_msgs/msg/TFMessage (/tf, /tf_static)
struct TFMessage {
  std::vector<TransformStamped> transforms;
};
// sensor_msgs/msg/TimeReference: a measurement's time on another clock (the flight controller's).
struct TimeReference {
  Header header;
  Time time_ref;
  std::string source;
};
// sensor_msgs/msg/PointField
struct PointField {
  enum : uint8_t { kInt8 = 1, kUint8 = 2, kInt16 = 3, kUint16 = 4, kInt32 = 5, kUint32 = 6, kFloat32 = 7, kFloat64 = 8 };
  std::string name;
  uint32_t offset = 0;
  uint8_t datatype = 0;
  uint32_t count = 1;
};
// sensor_msgs/msg/PointCloud2
struct PointCloud2 {
  Header header;
  uint32_t height = 1;
  uint32_t width = 0;
  std::vector<PointField> fields;
  bool is_bigendian = false;
  uint32_t point_step = 0;
  uint32_t row_step = 0;
  std::vector<uint8_t> data;
  bool is_dense = true;
};

// sensor_msgs/msg/RegionOfInterest
struct RegionOfInterest {
  uint32_t x_offset = 0, y_offset = 0, height = 0, width = 0;
  bool do_rectify = false;
};
// sensor_msgs/msg/CameraInfo: a pinhole camera's intrinsics and distortion ("plumb_bob",
// "equidistant"); the MEI and wide models have no CameraInfo form.
struct CameraInfo {
  Header header;
  uint32_t height = 0;
  uint32_t width = 0;
  std::string distortion_model;
  std::vector<double> d;
  std::array<double, 9> k{};
  std::array<double, 9> r{};
  std::array<double, 12> p{};
  uint32_t binning_x = 0;
  uint32_t binning_y = 0;
  RegionOfInterest roi;
};
// geometry_msgs/msg/Vector3Stamped
struct Vector3Stamped {
  Header header;
  Vector3 vector;
};
// nav_msgs/msg/Path
struct Path {
  Header header;
  std::vector<PoseStamped> poses;
};
// diagnostic_msgs/msg/KeyValue, DiagnosticStatus, DiagnosticArray (/diagnostics: the recorder's
// and live's health, as Foxglove's and rqt's diagnostics panels read it).
struct KeyValue {
  std::string key;
  std::string value;
};
struct DiagnosticStatus {
  enum : uint8_t { kOk = 0, kWarn = 1, kError = 2, kStale = 3 };
  uint8_t level = kOk;
  std::string name;
  std::string message;
  std::string hardware_id;
  std::vector<KeyValue> values;
};
struct DiagnosticArray {
  Header header;
  std::vector<DiagnosticStatus> status;
};

template <typename A>
void Fields(A& a, Time& m) {
  a(m.sec);
  a(m.nanosec);
}
template <typename A>
void Fields(A& a, Header& m) {
  a(m.stamp);
  a(m.frame_id);
}
template <typename A>
void Fields(A& a, Vector3& m) {
  a(m.x);
  a(m.y);
  a(m.z);
}
template <typename A>
void Fields(A& a, Point& m) {
  a(m.x);
  a(m.y);
  a(m.z);
}
template <typename A>
void Fields(A& a, Quaternion& m) {
  a(m.x);
  a(m.y);
  a(m.z);
  a(m.w);
}
template <typename A>
void Fields(A& a, Pose& m) {
  a(m.position);
  a(m.orientation);
}
template <typename A>
void Fields(A& a, Twist& m) {
  a(m.linear);
  a(m.angular);
}
template <typename A>
void Fields(A& a, PoseWithCovariance& m) {
  a(m.pose);
  a(m.covariance);
}
template <typename A>
void Fields(A& a, TwistWithCovariance& m) {
  a(m.twist);
  a(m.covariance);
}
template <typename A>
void Fields(A& a, Image& m) {
  a(m.header);
  a(m.height);
  a(m.width);
  a(m.encoding);
  a(m.is_bigendian);
  a(m.step);
  a(m.data);
}
template <typename A>
void Fields(A& a, CompressedImage& m) {
  a(m.header);
  a(m.format);
  a(m.data);
}
template <typename A>
void Fields(A& a, Imu& m) {
  a(m.header);
  a(m.orientation);
  a(m.orientation_covariance);
  a(m.angular_velocity);
  a(m.angular_velocity_covariance);
  a(m.linear_acceleration);
  a(m.linear_acceleration_covariance);
}
template <typename A>
void Fields(A& a, PoseStamped& m) {
  a(m.header);
  a(m.pose);
}
template <typename A>
void Fields(A& a, Odometry& m) {
  a(m.header);
  a(m.child_frame_id);
  a(m.pose);
  a(m.twist);
}
template <typename A>
void Fields(A& a, PoseWithCovarianceStamped& m) {
  a(m.header);
  a(m.pose);
}
template <typename A>
void Fields(A& a, Transform& m) {
  a(m.translation);
  a(m.rotation);
}
template <typename A>
void Fields(A& a, TransformStamped& m) {
  a(m.header);
  a(m.child_frame_id);
  a(m.transform);
}
template <typename A>
void Fields(A& a, TFMessage& m) {
  a(m.transforms);
}
template <typename A>
void Fields(A& a, TimeReference& m) {
  a(m.header);
  a(m.time_ref);
  a(m.source);
}
template <typename A>
void Fields(A& a, RegionOfInterest& m) {
  a(m.x_offset);
  a(m.y_offset);
  a(m.height);
  a(m.width);
  a(m.do_rectify);
}
template <typename A>
void Fields(A& a, CameraInfo& m) {
  a(m.header);
  a(m.height);
  a(m.width);
  a(m.distortion_model);
  a(m.d);
  a(m.k);
  a(m.r);
  a(m.p);
  a(m.binning_x);
  a(m.binning_y);
  a(m.roi);
}
template <typename A>
void Fields(A& a, Path& m) {
  a(m.header);
  a(m.poses);
}
template <typename A>
void Fields(A& a, Vector3Stamped& m) {
  a(m.header);
  a(m.vector);
}
template <typename A>
void Fields(A& a, KeyValue& m) {
  a(m.key);
  a(m.value);
}
template <typename A>
void Fields(A& a, DiagnosticStatus& m) {
  a(m.level);
  a(m.name);
  a(m.message);
  a(m.hardware_id);
  a(m.values);
}
template <typename A>
void Fields(A& a, DiagnosticArray& m) {
  a(m.header);
  a(m.status);
}
template <typename A>
void Fields(A& a, PointField& m) {
  a(m.name);
  a(m.offset);
  a(m.datatype);
  a(m.count);
}
template <typename A>
void Fields(A& a, PointCloud2& m) {
  a(m.header);
  a(m.height);
  a(m.width);
  a(m.fields);
  a(m.is_bigendian);
  a(m.point_step);
  a(m.row_step);
  a(m.data);
  a(m.is_dense);
}

// A message type's MCAP schema: name ("sensor_msgs/msg/Image"), encoding "ros2msg" and the
// definition text with every dependency appended after a line of 80 '=' and "MSG: pkg/Type".
struct MessageType {
  std::string name;
  std::string schema;
};
template <typename T>
const MessageType& TypeOf();
template <>
const MessageType& TypeOf<Image>();
template <>
const MessageType& TypeOf<CompressedImage>();
template <>
const MessageType& TypeOf<Imu>();
template <>
const MessageType& TypeOf<PoseStamped>();
template <>
const MessageType& TypeOf<Odometry>();
template <>
const MessageType& TypeOf<PointCloud2>();
template <>
const MessageType& TypeOf<TimeReference>();
template <>
const MessageType& TypeOf<PoseWithCovarianceStamped>();
template <>
const MessageType& TypeOf<TransformStamped>();
template <>
const MessageType& TypeOf<TFMessage>();
template <>
const MessageType& TypeOf<CameraInfo>();
template <>
const MessageType& TypeOf<Path>();
template <>
const MessageType& TypeOf<DiagnosticArray>();

inline constexpr const char* kSchemaEncoding = "ros2msg";
inline constexpr const char* kMessageEncoding = "cdr";

template <typename T>
std::string Encode(const T& msg) {
  cdr::CdrWriter w;
  w(msg);
  return w.Take();
}

// The CDR bytes of an Image up to its pixels, for a message whose data has `data_size` bytes:
// EncodeImageHead(m, n) followed by the n pixel bytes equals Encode(m) with those pixels (`m.data`
// itself is ignored). Lets a writer copy large images once.
std::string EncodeImageHead(const Image& msg, size_t data_size);

template <typename T>
Result<T> Decode(std::string_view bytes) {
  T msg;
  cdr::CdrReader r(bytes);
  r(msg);
  if (!r.ok()) return r.status(TypeOf<T>().name.c_str());
  return msg;
}

}  // namespace omni::formats::ros2
