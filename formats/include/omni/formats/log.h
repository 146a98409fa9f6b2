#pragma once
// OmniKit logs: MCAP files with ROS 2 messages and the rig calibration attached, so that a log is
// self-describing and opens in every MCAP tool. Kernels never touch MCAP: LogWriter takes frame
// sets, IMU samples and poses; LogReader gives them back in time order, with frame-set integrity
// flags (a set with a camera missing or a stamp mismatch is flagged, never merged).
//
// Topics: /cam<N>/image_raw (sensor_msgs/Image, all cameras of a set carry the trigger stamp),
// /imu0 (sensor_msgs/Imu), /mocap/pose (geometry_msgs/PoseStamped); attachments rig/camchain.yaml
// and rig/imu.yaml (Kalibr).

#include <Eigen/Core>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/mcap_writer.h"

namespace omni::formats::ros2 {
struct PointCloud2;
struct DiagnosticArray;
struct MessageType;
struct Imu;
}  // namespace omni::formats::ros2

namespace omni::formats {

inline constexpr const char* kImuTopic = "/imu0";
inline constexpr const char* kMocapTopic = "/mocap/pose";
// The results topics omni vio / omni depth write and omni live writes alike.
inline constexpr const char* kVioOdometryTopic = "/vio/odometry";         // Per frame.
inline constexpr const char* kVioImuOdometryTopic = "/vio/odometry_imu";  // Per IMU sample.
inline constexpr const char* kVioTracksTopic = "/vio/tracks";
inline constexpr const char* kVioLandmarksTopic = "/vio/landmarks";
inline constexpr const char* kDepthPointsTopic = "/depth/points";     // Body-frame clouds per frame set.
inline constexpr const char* kMapPointsTopic = "/map/points";         // The world map as it grows (live).
inline constexpr const char* kVioGyroBiasTopic = "/vio/bias/gyro";    // rad/s, per frame.
inline constexpr const char* kVioAccelBiasTopic = "/vio/bias/accel";  // m/s^2, per frame.
inline constexpr const char* kRigAttachment = "rig/camchain.yaml";
inline constexpr const char* kImuAttachment = "rig/imu.yaml";
std::string CameraTopic(int cam);  // "/cam<cam>/image_raw".
// The camera index of a camera topic, or -1.
int CameraIndexOfTopic(const std::string& topic);

struct ImuSample {
  int64_t t_ns = 0;
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // rad/s, IMU frame.
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  // m/s^2, IMU frame (specific force).
};

// The sensor_msgs/Imu of a sample (frame imu, no orientation): what /imu0 holds.
ros2::Imu ImuMessage(const ImuSample& s);

struct CameraImage {
  int width = 0;
  int height = 0;
  std::string encoding = "mono8";  // ROS image encoding.
  uint32_t step = 0;               // Bytes per row.
  std::vector<uint8_t> data;
};

struct FrameSet {
  enum class Integrity { kComplete, kIncomplete, kMismatched };
  int64_t t_ns = 0;                                // The trigger stamp.
  std::vector<std::optional<CameraImage>> images;  // One slot per rig camera; empty = missing.
  Integrity integrity = Integrity::kComplete;
};
const char* ToString(FrameSet::Integrity i);

struct StampedPose {
  int64_t t_ns = 0;
  SE3 pose;  // T_world_body.
};

class PathBuilder;  // scene_messages.h

struct LogWriterOptions {
  McapWriterOptions mcap;  // Chunking and compression of the file.
  // What a 3D viewer needs beside the data (scene_messages.h): /tf_static (the rig, before the
  // first message), /cam<N>/camera_info with each image (pinhole models), /tf world -> imu beside
  // /vio/odometry, and /vio/path, /mocap/path re-published as the trajectories grow.
  bool scene = true;
};

class LogWriter {
 public:
  // Creates `path` (through a temporary name; the file appears under `path` only when Close()
  // succeeds, so an interrupted write never leaves a file that looks complete) and attaches the rig.
  static Result<std::unique_ptr<LogWriter>> Create(const std::string& path, const Rig& rig, const LogWriterOptions& options = {});
  // Every message a writer makes, as it makes it: topic, type, stamp and the CDR bytes a log holds.
  using MessageObserver = std::function<void(const std::string& topic, const ros2::MessageType& type, int64_t t_ns, std::string_view cdr)>;
  // No file: the messages go to `observer` alone (a live view streams what a results log would
  // hold, byte for byte). Images are not passed on (a stream sends previews); their camera_info is.
  static std::unique_ptr<LogWriter> CreateStream(const Rig& rig, MessageObserver observer);
  ~LogWriter();

  // All present images are written with the set's stamp. images.size() must equal the rig's
  // camera count.
  Status WriteFrameSet(const FrameSet& set);
  Status WriteImu(const ImuSample& sample);
  Status WritePose(const std::string& topic, int64_t t_ns, const SE3& T_world_body, const std::string& frame_id = "world");
  // A nav_msgs/Odometry: pose T_world_body, velocity (given in the world frame, written in the
  // body frame as the message defines), angular rate in the body frame.
  Status WriteOdometry(const std::string& topic, int64_t t_ns, const SE3& T_world_body, const Eigen::Vector3d& v_world, const Eigen::Vector3d& omega_body,
                       const std::string& frame_id = "world", const std::string& child_frame_id = "imu");
  // A sensor_msgs/PointCloud2 (x, y, z float32, plus the scalar field as float32 when present).
  Status WritePointCloud(const std::string& topic, int64_t t_ns, const std::vector<Eigen::Vector3f>& points, const std::vector<float>& scalars,
                         const std::string& scalar_name, const std::string& frame_id);
  // Any sensor_msgs/PointCloud2 (fields of the caller's choosing: feature tracks, ...).
  Status WritePointCloud2(const std::string& topic, int64_t t_ns, const ros2::PointCloud2& msg);
  // A sensor_msgs/TimeReference: the measurement stamped t_ns (host) was stamped ref_ns by `source`.
  Status WriteTimeReference(const std::string& topic, int64_t t_ns, int64_t ref_ns, const std::string& source);
  // Another static transform for /tf_static (`child` in `parent`: a LiDAR on the body), before the
  // first message; after it, an error.
  Status AddStaticTransform(const std::string& parent, const std::string& child, const SE3& T_parent_child);
  // A geometry_msgs/Vector3Stamped (the estimator's IMU biases, in the imu frame).
  Status WriteVector3(const std::string& topic, int64_t t_ns, const Eigen::Vector3d& v, const std::string& frame_id);
  // A tf2_msgs/TFMessage of one transform: `child` in `parent` (T_parent_child).
  Status WriteTransform(const std::string& topic, int64_t t_ns, const std::string& parent, const std::string& child, const SE3& T_parent_child);
  // diagnostic_msgs/DiagnosticArray on /diagnostics (the recorder's and live's health).
  Status WriteDiagnostics(int64_t t_ns, const ros2::DiagnosticArray& msg);
  Status WriteMetadata(const std::string& name, const mcap::StringMap& values);
  // Finishes the file (the trajectories' last Path messages first) and moves it into place.
  Status Close();

  McapWriter& mcap() { return *writer_; }  // Not for a stream.

 private:
  LogWriter() = default;
  Result<uint16_t> Channel(const std::string& topic, const std::string& type_name, const std::string& schema);
  template <typename T>
  Status Write(const std::string& topic, int64_t t_ns, const T& msg);
  // The scene messages (LogWriterOptions::scene): /tf_static before the first message.
  Status BeforeMessage(int64_t t_ns);
  Status AddToPath(const std::string& path_topic, const std::string& frame_id, int64_t t_ns, const SE3& T);

  Rig rig_;
  bool scene_ = true, static_written_ = false;
  MessageObserver observer_;
  std::vector<std::tuple<std::string, std::string, SE3>> extra_static_;
  std::map<std::string, std::unique_ptr<PathBuilder>> paths_;

  std::string path_, tmp_path_;
  int num_cameras_ = 0;
  std::unique_ptr<FileSink> sink_;
  std::unique_ptr<McapWriter> writer_;
  std::map<std::string, uint16_t> channels_;
  std::map<std::string, uint16_t> schemas_;
  std::map<uint16_t, uint32_t> sequence_;
  bool closed_ = false;
};

struct LogReaderOptions {
  // Two image stamps closer than this (but not equal) are a mismatch, not two frame sets.
  int64_t mismatch_window_ns = 5'000'000;
  // A message that does not decode (a damaged image, a foreign encoding) stops Read with an error
  // naming it; otherwise it is skipped, counted and reported (Callbacks::skipped) and the rest of
  // the log is read.
  bool strict = false;
};

// A message LogReader::Read could not decode and skipped.
struct SkippedMessage {
  std::string topic;
  int64_t log_time_ns = 0;
  std::string reason;
};

// What Read skipped: every one counted, the first few kept for the summary.
struct SkippedMessages {
  static constexpr size_t kKept = 5;
  int count = 0;
  std::vector<SkippedMessage> first;
  void Add(SkippedMessage m);
  // "" when none; else "1 message skipped (did not decode): /cam2/image_raw at log time 12.345678901 s: <why>".
  std::string Summary() const;
};

class LogReader;
// The kernel commands' rule (omni vio, depth, live --replay): a damaged log (LogReader::Damage) is
// refused with an error that names the damage and the way out (`omni recover`, or
// --allow-damaged); with allow_damaged it is a warning and Ok.
Status CheckLogIntact(const LogReader& reader, const std::string& path, bool allow_damaged);

class LogReader {
 public:
  struct Callbacks {
    std::function<Status(const ImuSample&)> on_imu;
    std::function<Status(const FrameSet&)> on_frame_set;
    // geometry_msgs/PoseStamped, PoseWithCovarianceStamped, TransformStamped and nav_msgs/Odometry
    // topics (their poses, by header stamp).
    std::function<Status(const std::string& topic, const StampedPose&)> on_pose;
    // tf2_msgs/TFMessage topics: each transform (child in parent, by header stamp).
    std::function<Status(const std::string& topic, const std::string& parent, const std::string& child, const StampedPose&)> on_transform;
    // Where the messages skipped as undecodable are counted (not strict); may be null.
    SkippedMessages* skipped = nullptr;
  };

  static Result<std::unique_ptr<LogReader>> Open(const std::string& path, const LogReaderOptions& options = {});

  // The rig from the log's attachments (kNotFound when the log has none).
  const Result<Rig>& rig() const { return rig_; }
  int num_cameras() const;
  const McapIndexedReader& mcap() const { return *reader_; }
  const LogReaderOptions& options() const { return options_; }
  // What makes the log damaged, "" when it is whole: the problems met opening it (cut off before
  // its footer by a crash, a full disk or a copy that did not finish; a bad CRC, a chunk that does
  // not decompress), so that a read delivers less than the log held. A log written without a
  // summary but complete is whole.
  std::string Damage() const;
  // The log times of its first and last message (ns): from the summary's statistics, or from the
  // chunks a damaged log's scan found ({0, 0} for a log without messages).
  std::pair<int64_t, int64_t> MessageSpan() const;

  // Delivers everything in [start_ns, end_ns) in time order: a frame set after every message up
  // to its stamp and before any later one. Topics without a callback are not read at all. A
  // message that does not decode is skipped (a warning, Callbacks::skipped) or, with
  // LogReaderOptions::strict, ends the read with an error naming its topic and time.
  Status Read(const Callbacks& callbacks, int64_t start_ns = 0, int64_t end_ns = std::numeric_limits<int64_t>::max()) const;

 private:
  LogReader() : rig_(NotFoundError("no rig")) {}
  // The topics Read reads (those with a callback); *nothing when there are none.
  McapIndexedReader::MessageFilter Filter(const Callbacks& cb, int64_t start_ns, int64_t end_ns, bool* nothing) const;
  std::unique_ptr<FileSource> source_;
  std::unique_ptr<McapIndexedReader> reader_;
  Result<Rig> rig_;
  LogReaderOptions options_;
};

}  // namespace omni::formats
