#include "omni/formats/ros2_messages.h"

namespace omni::formats::ros2 {
namespace {

const std::string kSeparator = "\n" + std::string(80, '=') + "\n";

// Definitions without comments (the field lists of the ROS 2 Humble .msg files).
const char* kTimeDef = "int32 sec\nuint32 nanosec";
const char* kHeaderDef = "builtin_interfaces/Time stamp\nstring frame_id";
const char* kQuaternionDef = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1";
const char* kVector3Def = "float64 x\nfloat64 y\nfloat64 z";
const char* kPointDef = "float64 x\nfloat64 y\nfloat64 z";
const char* kPoseDef = "Point position\nQuaternion orientation";
const char* kTwistDef = "Vector3  linear\nVector3  angular";
const char* kPoseWithCovDef = "Pose pose\nfloat64[36] covariance";
const char* kTwistWithCovDef = "Twist twist\nfloat64[36] covariance";
const char* kPointFieldDef =
    "uint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\nuint8 UINT16  = 4\nuint8 INT32   = 5\n"
    "uint8 UINT32  = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8  datatype\nuint32 count";

std::string Dep(const char* name, const char* def) { return kSeparator + "MSG: " + name + "\n" + def; }

std::string Build(const char* main, std::initializer_list<std::pair<const char*, const char*>> deps) {
  std::string s = main;
  for (const auto& [name, def] : deps) s += Dep(name, def);
  return s + "\n";
}

}  // namespace

Time TimeFromNs(int64_t t_ns) {
  int64_t sec = t_ns / 1'000'000'000;
  int64_t ns = t_ns % 1'000'000'000;
  if (ns < 0) {
    ns += 1'000'000'000;
    --sec;
  }
  return Time{static_cast<int32_t>(sec), static_cast<uint32_t>(ns)};
}

int64_t TimeToNs(const Time& t) { return static_cast<int64_t>(t.sec) * 1'000'000'000 + t.nanosec; }

template <>
const MessageType& TypeOf<Image>() {
  static const MessageType t{"sensor_msgs/msg/Image", Build("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
                                                            "uint8 is_bigendian\nuint32 step\nuint8[] data",
                                                            {{"std_msgs/Header", kHeaderDef}, {"builtin_interfaces/Time", kTimeDef}})};
  return t;
}

template <>
const MessageType& TypeOf<CompressedImage>() {
  static const MessageType t{"sensor_msgs/msg/CompressedImage", Build("std_msgs/Header header\nstring format\nuint8[] data",
                                                                      {{"std_msgs/Header", kHeaderDef}, {"builtin_interfaces/Time", kTimeDef}})};
  return t;
}

template <>
const MessageType& TypeOf<Imu>() {
  static const MessageType t{"sensor_msgs/msg/Imu", Build("std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
                                                          "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
                                                          "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance",
                                                          {{"std_msgs/Header", kHeaderDef},
                                                           {"builtin_interfaces/Time", kTimeDef},
                                                           {"geometry_msgs/Quaternion", kQuaternionDef},
                                                           {"geometry_msgs/Vector3", kVector3Def}})};
  return t;
}

template <>
const MessageType& TypeOf<PoseStamped>() {
  static const MessageType t{"geometry_msgs/msg/PoseStamped", Build("std_msgs/Header header\nPose pose", {{"std_msgs/Header", kHeaderDef},
                                                                                                          {"builtin_interfaces/Time", kTimeDef},
                                                                                                          {"geometry_msgs/Pose", kPoseDef},
                                                                                                          {"geometry_msgs/Point", kPointDef},
                                                                                                          {"geometry_msgs/Quaternion", kQuaternionDef}})};
  return t;
}

template <>
const MessageType& TypeOf<TimeReference>() {
  static const MessageType t{"sensor_msgs/msg/TimeReference", Build("std_msgs/Header header\nbuiltin_interfaces/Time time_ref\nstring source",
                                                                    {{"std_msgs/Header", kHeaderDef}, {"builtin_interfaces/Time", kTimeDef}})};
  return t;
}

template <>
const MessageType& TypeOf<Odometry>() {
  static const MessageType t{"nav_msgs/msg/Odometry", Build("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                                                            "geometry_msgs/TwistWithCovariance twist",
                                                            {{"std_msgs/Header", kHeaderDef},
                                                             {"builtin_interfaces/Time", kTimeDef},
                                                             {"geometry_msgs/PoseWithCovariance", kPoseWithCovDef},
                                                             {"geometry_msgs/Pose", kPoseDef},
                                                             {"geometry_msgs/Point", kPointDef},
                                                             {"geometry_msgs/Quaternion", kQuaternionDef},
                                                             {"geometry_msgs/TwistWithCovariance", kTwistWithCovDef},
                                                             {"geometry_msgs/Twist", kTwistDef},
                                                             {"geometry_msgs/Vector3", kVector3Def}})};
  return t;
}

template <>
const MessageType& TypeOf<PoseWithCovarianceStamped>() {
  static const MessageType t{"geometry_msgs/msg/PoseWithCovarianceStamped",
                             Build("std_msgs/Header header\nPoseWithCovariance pose", {{"std_msgs/Header", kHeaderDef},
                                                                                       {"builtin_interfaces/Time", kTimeDef},
                                                                                       {"geometry_msgs/PoseWithCovariance", kPoseWithCovDef},
                                                                                       {"geometry_msgs/Pose", kPoseDef},
                                                                                       {"geometry_msgs/Point", kPointDef},
                                                                                       {"geometry_msgs/Quaternion", kQuaternionDef}})};
  return t;
}

namespace {
const char* kTransformDef = "Vector3 translation\nQuaternion rotation";
const char* kTransformStampedDef = "std_msgs/Header header\nstring child_frame_id\nTransform transform";
}  // namespace

template <>
const MessageType& TypeOf<TransformStamped>() {
  static const MessageType t{"geometry_msgs/msg/TransformStamped", Build(kTransformStampedDef, {{"std_msgs/Header", kHeaderDef},
                                                                                                {"builtin_interfaces/Time", kTimeDef},
                                                                                                {"geometry_msgs/Transform", kTransformDef},
                                                                                                {"geometry_msgs/Vector3", kVector3Def},
                                                                                                {"geometry_msgs/Quaternion", kQuaternionDef}})};
  return t;
}

template <>
const MessageType& TypeOf<TFMessage>() {
  static const MessageType t{"tf2_msgs/msg/TFMessage",
                             Build("geometry_msgs/TransformStamped[] transforms", {{"geometry_msgs/TransformStamped", kTransformStampedDef},
                                                                                   {"std_msgs/Header", kHeaderDef},
                                                                                   {"builtin_interfaces/Time", kTimeDef},
                                                                                   {"geometry_msgs/Transform", kTransformDef},
                                                                                   {"geometry_msgs/Vector3", kVector3Def},
                                                                                   {"geometry_msgs/Quaternion", kQuaternionDef}})};
  return t;
}

template <>
const MessageType& TypeOf<PointCloud2>() {
  static const MessageType t{"sensor_msgs/msg/PointCloud2",
                             Build("std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\n"
                                   "bool    is_bigendian\nuint32  point_step\nuint32  row_step\nuint8[] data\n"
                                   "bool is_dense",
                                   {{"std_msgs/Header", kHeaderDef}, {"builtin_interfaces/Time", kTimeDef}, {"sensor_msgs/PointField", kPointFieldDef}})};
  return t;
}

template <>
const MessageType& TypeOf<CameraInfo>() {
  static const MessageType t{"sensor_msgs/msg/CameraInfo",
                             Build("std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\n"
                                   "float64[9]  k\nfloat64[9]  r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi",
                                   {{"std_msgs/Header", kHeaderDef},
                                    {"builtin_interfaces/Time", kTimeDef},
                                    {"sensor_msgs/RegionOfInterest", "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify"}})};
  return t;
}

template <>
const MessageType& TypeOf<Path>() {
  static const MessageType t{"nav_msgs/msg/Path", Build("std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
                                                        {{"std_msgs/Header", kHeaderDef},
                                                         {"builtin_interfaces/Time", kTimeDef},
                                                         {"geometry_msgs/PoseStamped", "std_msgs/Header header\nPose pose"},
                                                         {"geometry_msgs/Pose", kPoseDef},
                                                         {"geometry_msgs/Point", kPointDef},
                                                         {"geometry_msgs/Quaternion", kQuaternionDef}})};
  return t;
}

template <>
const MessageType& TypeOf<Vector3Stamped>() {
  static const MessageType t{"geometry_msgs/msg/Vector3Stamped",
                             Build("std_msgs/Header header\nVector3 vector",
                                   {{"std_msgs/Header", kHeaderDef}, {"builtin_interfaces/Time", kTimeDef}, {"geometry_msgs/Vector3", kVector3Def}})};
  return t;
}

template <>
const MessageType& TypeOf<DiagnosticArray>() {
  static const MessageType t{"diagnostic_msgs/msg/DiagnosticArray",
                             Build("std_msgs/Header header\nDiagnosticStatus[] status",
                                   {{"std_msgs/Header", kHeaderDef},
                                    {"builtin_interfaces/Time", kTimeDef},
                                    {"diagnostic_msgs/DiagnosticStatus",
                                     "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\nstring message\n"
                                     "string hardware_id\nKeyValue[] values"},
                                    {"diagnostic_msgs/KeyValue", "string key\nstring value"}})};
  return t;
}

std::string EncodeImageHead(const Image& msg, size_t data_size) {
  // `data` is the last field, a uint8 sequence: a 4-aligned uint32 length, then the bytes, no
  // padding after. Encoding the message without pixels ends in that length (0); patch it.
  Image head;
  head.header = msg.header;
  head.height = msg.height;
  head.width = msg.width;
  head.encoding = msg.encoding;
  head.is_bigendian = msg.is_bigendian;
  head.step = msg.step;
  std::string out = Encode(head);
  const uint32_t n = static_cast<uint32_t>(data_size);
  for (int i = 0; i < 4; ++i) out[out.size() - 4 + i] = static_cast<char>((n >> (8 * i)) & 0xFF);
  return out;
}

}  // namespace omni::formats::ros2
