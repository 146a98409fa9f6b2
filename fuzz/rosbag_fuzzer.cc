// libFuzzer target: arbitrary bytes as a ROS 1 bag (Ros1BagReader::FromBytes: the index, or the
// scan of a bag without one; chunks none / bz2 / lz4) and every message it yields through the
// decoders the importer uses (IMU, images to mono8, poses, tf). Any crash, hang, sanitizer report
// or allocation beyond the input's size (-malloc_limit_mb) is a finding; error returns are fine.
#include <cstddef>
#include <cstdint>
#include <string>

#include "omni/formats/rosbag.h"

using namespace omni::formats;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto bag = Ros1BagReader::FromBytes("fuzz.bag", std::string(reinterpret_cast<const char*>(data), size));
  if (!bag.ok()) return 0;
  (void)(*bag)->info().Summary();
  (void)(*bag)->Read([](const BagConnection& c, int64_t, std::string_view msg) {
    int64_t stamp = 0;
    (void)DecodeImuMessage("sensor_msgs/Imu", msg);
    (void)DecodeMono8Image(c.type == "sensor_msgs/Image" ? c.type : "sensor_msgs/CompressedImage", msg, &stamp);
    (void)DecodePoseMessage("nav_msgs/Odometry", msg);
    (void)DecodePoseMessage("geometry_msgs/PoseStamped", msg);
    (void)DecodeTfMessage("tf2_msgs/TFMessage", msg);
    // The same bytes as ROS 2 CDR.
    (void)DecodeImuMessage("sensor_msgs/msg/Imu", msg);
    (void)DecodeTfMessage("tf2_msgs/msg/TFMessage", msg);
    return omni::Status::Ok();
  });
  return 0;
}
