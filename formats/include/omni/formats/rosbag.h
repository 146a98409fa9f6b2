#pragma once
// Robot bags as other tools write them, behind one reader interface (BagReader):
// - ROS 1 bags (format 2.0, what `rosbag record` writes): chunks uncompressed, bz2 or lz4; the
//   index at the end (connections, chunk infos) for the summary; a bag cut off without its index is
//   read by scanning its chunks, as `rosbag reindex` does, up to the last whole record (what was
//   lost is counted, never passed off as complete).
// - ROS 2 bags (rosbag2): a folder with metadata.yaml and its .mcap or .db3 (sqlite3) files, or one
//   such file alone.
// Messages come with their connection (topic, type, md5sum, message definition), record time and
// serialized bytes (ROS 1 serialization or CDR); the Decode*Message helpers read the types OmniKit
// imports from either.

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::formats {

struct BagConnection {
  uint32_t id = 0;
  std::string topic, type, md5sum, message_definition, callerid;
};

struct BagInfo {
  std::string path;
  std::string format = "ROS 1 bag 2.0";  // Or "ROS 2 bag (mcap)", "ROS 2 bag (sqlite3)".
  uint64_t file_size = 0;
  std::vector<BagConnection> connections;       // By id.
  std::map<uint32_t, uint64_t> message_counts;  // Per connection id.
  std::map<uint32_t, std::pair<int64_t, int64_t>> time_spans;  // Per connection id: first and last record time, where known.
  int64_t start_ns = 0, end_ns = 0;             // Record times of the first and last message.
  uint64_t chunks = 0;
  std::map<std::string, uint64_t> chunk_compression;  // "none" / "bz2" / "lz4" -> chunks.
  bool indexed = true;        // The index (connections and chunk infos) was there; false: read by scanning.
  uint64_t bytes_lost = 0;    // A cut-off tail: bytes after the last whole record.
  std::vector<std::string> warnings;  // Each names the file.

  uint64_t messages() const;
  // Widens connection `id`'s time span to [first, last].
  void AddSpan(uint32_t id, int64_t first, int64_t last);
  // The connections of a topic (a topic may have several, one per publisher).
  std::vector<const BagConnection*> ConnectionsOf(const std::string& topic) const;
  std::string Summary() const;  // As `rosbag info`: path, duration, messages, compression, topics.
  std::string ToJson() const;   // The same as JSON (omni info --json).
};

class BagReader {
 public:
  virtual ~BagReader() = default;
  virtual const BagInfo& info() const = 0;
  // Every message of `topics` (empty: all), in file order (ROS 1: chunk by chunk; ROS 2: by record
  // time). `data` lives until the callback returns.
  using MessageCallback = std::function<Status(const BagConnection& connection, int64_t record_t_ns, std::string_view data)>;
  virtual Status Read(const MessageCallback& callback, const std::set<std::string>& topics = {}) = 0;
};

// A ROS 1 bag file, a ROS 2 bag folder (metadata.yaml), or a ROS 2 bag's .db3 / .mcap file.
Result<std::unique_ptr<BagReader>> OpenBag(const std::string& path);
// Whether OpenBag takes `path` as a bag: a ROS 1 bag (by its magic), a folder with metadata.yaml,
// or a .db3 file. (A lone .mcap is an MCAP file first: OmniKit logs are too.)
bool IsBag(const std::string& path);

class Ros1BagReader : public BagReader {
 public:
  // Reads the bag header and the index (or, without one, scans the whole bag for the summary).
  static Result<std::unique_ptr<Ros1BagReader>> Open(const std::string& path);
  // The same from bytes in memory (`name` for messages).
  static Result<std::unique_ptr<Ros1BagReader>> FromBytes(const std::string& name, std::string data);
  ~Ros1BagReader() override;

  const BagInfo& info() const override { return info_; }

  // A record cut off at the end stops the read without an error (info().bytes_lost says how much);
  // a damaged record inside the bag is an error naming its offset.
  Status Read(const MessageCallback& callback, const std::set<std::string>& topics = {}) override;

 private:
  Ros1BagReader() = default;
  Status Scan(const MessageCallback* callback, const std::set<std::string>& topics, bool collect);
  std::string path_;
  std::string data_;  // The file (read once; bags of a flight fit memory comfortably).
  uint64_t first_record_ = 0;
  BagInfo info_;
};

// Whether a path names a ROS 1 bag (by its magic line), without reading the rest.
bool IsRos1Bag(const std::string& path);

// ---- Messages of either ROS, by their type name ("sensor_msgs/Image" in ROS 1, "sensor_msgs/msg/Image"
// in ROS 2, CDR). BareType drops the "/msg" of ROS 2 names.
std::string BareType(const std::string& type);
// Whether a type name is ROS 2's ("sensor_msgs/msg/Imu"), whose messages are CDR.
bool IsRos2Type(const std::string& type);
bool IsImageType(const std::string& type);   // Image, CompressedImage.
bool IsImuType(const std::string& type);
bool IsPoseType(const std::string& type);    // PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped.
bool IsTfType(const std::string& type);      // tf2_msgs/TFMessage (tf/tfMessage).
struct BagTransform {
  std::string parent, child;
  StampedPose pose;  // T_parent_child at the header stamp.
};
Result<ImuSample> DecodeImuMessage(const std::string& type, std::string_view data);
// An image as mono8, decoded (JPEG / PNG) or converted (mono16, bgr8, rgb8, bgra8, rgba8); its header stamp.
Result<CameraImage> DecodeMono8Image(const std::string& type, std::string_view data, int64_t* stamp_ns);
Result<StampedPose> DecodePoseMessage(const std::string& type, std::string_view data);
Result<std::vector<BagTransform>> DecodeTfMessage(const std::string& type, std::string_view data);

// ---- ROS 1 message decoders (little-endian, packed, strings and arrays with a uint32 length).
namespace ros1 {

struct Header {
  uint32_t seq = 0;
  int64_t stamp_ns = 0;
  std::string frame_id;
};
struct Imu {
  Header header;
  ImuSample sample;  // t_ns = header stamp.
};
struct Image {        // sensor_msgs/Image.
  Header header;
  CameraImage image;
};
struct CompressedImage {  // sensor_msgs/CompressedImage.
  Header header;
  std::string format;     // "jpeg", "png", "mono8; jpeg compressed mono8", ...
  std::string data;
};
struct Transform {    // geometry_msgs/TransformStamped.
  Header header;
  std::string child_frame_id;
  SE3 T_parent_child;
};

Result<Imu> DecodeImu(std::string_view data);
Result<Image> DecodeImage(std::string_view data);
Result<CompressedImage> DecodeCompressedImage(std::string_view data);
// geometry_msgs/PoseStamped, PoseWithCovarianceStamped and nav_msgs/Odometry (by type name): the pose.
Result<StampedPose> DecodePose(const std::string& type, std::string_view data, std::string* frame_id = nullptr,
                               std::string* child_frame_id = nullptr);
Result<Transform> DecodeTransformStamped(std::string_view data);
Result<std::vector<Transform>> DecodeTfMessage(std::string_view data);  // tf2_msgs/TFMessage (tf/tfMessage).

}  // namespace ros1
}  // namespace omni::formats
