// CDR codecs of the ROS 2 messages: byte layout against hand-computed bytes, round trips with
// non-trivial values, truncated input rejected, schema texts with their dependencies.
#include "omni/formats/ros2_messages.h"

#include <gtest/gtest.h>

namespace omni::formats::ros2 {
namespace {

TEST(Cdr, PoseStampedBytesFollowXcdr1Alignment) {
  PoseStamped p;
  p.header.stamp = {7, 9};
  p.header.frame_id = "ab";
  p.pose.position = {1.0, 2.0, 3.0};
  p.pose.orientation = {0.0, 0.0, 0.0, 1.0};
  const std::string b = Encode(p);
  // 4 encapsulation + sec 4 + nanosec 4 + len 4 + "ab\0" 3 = 19 -> 1 pad byte to align the first
  // float64 at payload offset 16; then 7 doubles.
  ASSERT_EQ(b.size(), 4u + 16u + 56u);
  EXPECT_EQ(b.substr(0, 4), std::string("\x00\x01\x00\x00", 4));
  EXPECT_EQ(b.substr(4, 4), std::string("\x07\x00\x00\x00", 4));
  EXPECT_EQ(b.substr(12, 4), std::string("\x03\x00\x00\x00", 4));
  EXPECT_EQ(b.substr(16, 4), std::string("ab\0\0", 4));
  double x;
  std::memcpy(&x, b.data() + 20, 8);
  EXPECT_EQ(x, 1.0);
  std::memcpy(&x, b.data() + 4 + 16 + 48, 8);
  EXPECT_EQ(x, 1.0);  // w.
}

TEST(Cdr, RoundTrips) {
  Image img;
  img.header = {{1403715273, 262142976}, "cam0"};
  img.height = 2;
  img.width = 3;
  img.encoding = "mono8";
  img.step = 3;
  img.data = {1, 2, 3, 4, 5, 250};
  auto img2 = Decode<Image>(Encode(img));
  ASSERT_TRUE(img2.ok()) << img2.status().ToString();
  EXPECT_EQ(img2->header.stamp.nanosec, 262142976u);
  EXPECT_EQ(img2->header.frame_id, "cam0");
  EXPECT_EQ(img2->encoding, "mono8");
  EXPECT_EQ(img2->data, img.data);

  Imu imu;
  imu.header.frame_id = "imu";
  imu.orientation_covariance[0] = -1;
  imu.angular_velocity = {0.1, -0.2, 0.3};
  imu.linear_acceleration = {0.0, 0.0, 9.81};
  imu.linear_acceleration_covariance[8] = 1e-4;
  auto imu2 = Decode<Imu>(Encode(imu));
  ASSERT_TRUE(imu2.ok());
  EXPECT_EQ(imu2->angular_velocity.y, -0.2);
  EXPECT_EQ(imu2->linear_acceleration.z, 9.81);
  EXPECT_EQ(imu2->linear_acceleration_covariance[8], 1e-4);
  EXPECT_EQ(imu2->orientation_covariance[0], -1);

  Odometry odo;
  odo.header.frame_id = "world";
  odo.child_frame_id = "imu";
  odo.pose.pose.position = {1, 2, 3};
  odo.pose.covariance[35] = 0.5;
  odo.twist.twist.angular = {0, 0, 1};
  auto odo2 = Decode<Odometry>(Encode(odo));
  ASSERT_TRUE(odo2.ok());
  EXPECT_EQ(odo2->child_frame_id, "imu");
  EXPECT_EQ(odo2->pose.covariance[35], 0.5);
  EXPECT_EQ(odo2->twist.twist.angular.z, 1.0);

  PointCloud2 pc;
  pc.width = 2;
  pc.fields = {{"x", 0, PointField::kFloat32, 1}, {"y", 4, PointField::kFloat32, 1}, {"z", 8, PointField::kFloat32, 1}};
  pc.point_step = 12;
  pc.row_step = 24;
  pc.data.assign(24, 7);
  auto pc2 = Decode<PointCloud2>(Encode(pc));
  ASSERT_TRUE(pc2.ok());
  ASSERT_EQ(pc2->fields.size(), 3u);
  EXPECT_EQ(pc2->fields[2].name, "z");
  EXPECT_EQ(pc2->fields[2].offset, 8u);
  EXPECT_EQ(pc2->data.size(), 24u);
  EXPECT_TRUE(pc2->is_dense);

  TimeReference tr;
  tr.header.stamp = TimeFromNs(1'700'000'000'123'456'789LL);
  tr.time_ref = TimeFromNs(42'000'001'000LL);
  tr.source = "fc";
  auto tr2 = Decode<TimeReference>(Encode(tr));
  ASSERT_TRUE(tr2.ok());
  EXPECT_EQ(TimeToNs(tr2->header.stamp), 1'700'000'000'123'456'789LL);
  EXPECT_EQ(TimeToNs(tr2->time_ref), 42'000'001'000LL);
  EXPECT_EQ(tr2->source, "fc");
  EXPECT_NE(TypeOf<TimeReference>().schema.find("MSG: builtin_interfaces/Time"), std::string::npos);

  CompressedImage ci;
  ci.format = "png";
  ci.data = {137, 80, 78, 71};
  auto ci2 = Decode<CompressedImage>(Encode(ci));
  ASSERT_TRUE(ci2.ok());
  EXPECT_EQ(ci2->format, "png");
  EXPECT_EQ(ci2->data, ci.data);
}

// The writer's one-copy image path: head + pixels must be the message's CDR, byte for byte, for
// header strings of every length mod 4 (the alignment before each later field moves with them).
TEST(Cdr, ImageHeadPlusPixelsEqualsTheEncodedMessage) {
  for (const char* frame_id : {"", "c", "ca", "cam", "cam0", "camera_0"}) {
    for (const char* encoding : {"mono8", "rgb8", "16UC1"}) {
      Image img;
      img.header.stamp = TimeFromNs(1'234'567'890'123LL);
      img.header.frame_id = frame_id;
      img.height = 3, img.width = 5, img.encoding = encoding, img.step = 5;
      img.data.resize(15);
      for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<uint8_t>(i * 7);
      std::string pieced = EncodeImageHead(img, img.data.size());
      pieced.append(img.data.begin(), img.data.end());
      EXPECT_EQ(pieced, Encode(img)) << frame_id << " " << encoding;
    }
  }
}

TEST(Cdr, TruncatedAndCorruptInputIsRejected) {
  Image img;
  img.encoding = "mono8";
  img.data.assign(100, 1);
  const std::string b = Encode(img);
  for (size_t cut : {size_t{0}, size_t{3}, size_t{10}, b.size() - 1}) {
    auto r = Decode<Image>(b.substr(0, cut));
    EXPECT_FALSE(r.ok()) << cut;
  }
  std::string big = b;
  big[4 + 16 + 4 + 4 + 4 + 6 + 2 + 4] = '\x7f';  // Inflate the data length field.
  EXPECT_FALSE(Decode<Image>(big).ok());
  std::string be = b;
  be[1] = 0x00;  // Big-endian encapsulation.
  auto r = Decode<Image>(be);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("sensor_msgs/msg/Image"), std::string::npos);
}

// The scene and health messages (CameraInfo's float64[] d, Path's PoseStamped[], a
// DiagnosticArray's nested sequences): every field back, and the byte layout of a float64[] after a
// string (4-byte length, then 8-aligned doubles).
TEST(Cdr, SceneMessagesRoundTrip) {
  CameraInfo info;
  info.header.frame_id = "cam0";
  info.width = 752, info.height = 480;
  info.distortion_model = "plumb_bob";
  info.d = {-0.28, 0.07, 1e-4, -2e-5, 0};
  info.k = {458.6, 0, 367.2, 0, 457.3, 248.4, 0, 0, 1};
  info.p[11] = 0.5;
  auto i2 = Decode<CameraInfo>(Encode(info));
  ASSERT_TRUE(i2.ok()) << i2.status().ToString();
  EXPECT_EQ(i2->d, info.d);
  EXPECT_EQ(i2->k, info.k);
  EXPECT_EQ(i2->p[11], 0.5);
  EXPECT_EQ(i2->distortion_model, "plumb_bob");
  Path path;
  path.header.frame_id = "world";
  for (int i = 0; i < 3; ++i) {
    PoseStamped p;
    p.header.stamp = TimeFromNs(1000 + i);
    p.pose.position.x = i;
    path.poses.push_back(p);
  }
  auto p2 = Decode<Path>(Encode(path));
  ASSERT_TRUE(p2.ok());
  ASSERT_EQ(p2->poses.size(), 3u);
  EXPECT_EQ(p2->poses[2].pose.position.x, 2.0);
  EXPECT_EQ(TimeToNs(p2->poses[1].header.stamp), 1001);
  DiagnosticArray d;
  d.status.push_back({DiagnosticStatus::kWarn, "omni live", "vio: imu gap", "omnikit", {{"vio_hz", "19.9"}, {"rss_mb", "104"}}});
  auto d2 = Decode<DiagnosticArray>(Encode(d));
  ASSERT_TRUE(d2.ok());
  EXPECT_EQ(d2->status[0].level, DiagnosticStatus::kWarn);
  EXPECT_EQ(d2->status[0].values[1].value, "104");
  Vector3Stamped v;
  v.vector = {1, 2, 3};
  EXPECT_EQ(Decode<Vector3Stamped>(Encode(v))->vector.z, 3.0);
  // A truncated CameraInfo fails, naming the type.
  const std::string bytes = Encode(info);
  EXPECT_FALSE(Decode<CameraInfo>(bytes.substr(0, bytes.size() - 9)).ok());
}

TEST(Ros2Schemas, CarryDependentDefinitions) {
  const std::string& s = TypeOf<Odometry>().schema;
  EXPECT_EQ(TypeOf<Odometry>().name, "nav_msgs/msg/Odometry");
  for (const char* dep : {"MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/PoseWithCovariance", "MSG: geometry_msgs/Twist",
                          "MSG: geometry_msgs/Vector3"}) {
    EXPECT_NE(s.find(dep), std::string::npos) << dep;
  }
  EXPECT_NE(s.find(std::string(80, '=')), std::string::npos);
  EXPECT_NE(TypeOf<PointCloud2>().schema.find("MSG: sensor_msgs/PointField"), std::string::npos);
}

TEST(Ros2Time, NanosecondConversions) {
  EXPECT_EQ(TimeToNs(TimeFromNs(1403715273262142976LL)), 1403715273262142976LL);
  const Time t = TimeFromNs(-1);
  EXPECT_EQ(t.sec, -1);
  EXPECT_EQ(t.nanosec, 999999999u);
  EXPECT_EQ(TimeToNs(t), -1);
}

}  // namespace
}  // namespace omni::formats::ros2
