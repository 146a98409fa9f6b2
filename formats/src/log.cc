#include "omni/formats/log.h"

#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <variant>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/time.h"
#include "omni/formats/ros2_messages.h"
#include "omni/formats/rosbag.h"
#include "omni/formats/scene_messages.h"

namespace omni::formats {

std::string CameraTopic(int cam) { return "/cam" + std::to_string(cam) + "/image_raw"; }

int CameraIndexOfTopic(const std::string& topic) {
  const std::string suffix = "/image_raw";
  if (topic.rfind("/cam", 0) != 0 || topic.size() <= 4 + suffix.size() || topic.compare(topic.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return -1;
  }
  const std::string digits = topic.substr(4, topic.size() - 4 - suffix.size());
  if (digits.empty() || digits.size() > 3 || digits.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stoi(digits);
}

const char* ToString(FrameSet::Integrity i) {
  switch (i) {
    case FrameSet::Integrity::kComplete:
      return "complete";
    case FrameSet::Integrity::kIncomplete:
      return "incomplete";
    case FrameSet::Integrity::kMismatched:
      return "mismatched";
  }
  return "?";
}

// --- Writer -------------------------------------------------------------------------------------

Result<std::unique_ptr<LogWriter>> LogWriter::Create(const std::string& path, const Rig& rig, const LogWriterOptions& options) {
  OMNI_RETURN_IF_ERROR(CheckOutputPath(path));
  std::unique_ptr<LogWriter> w(new LogWriter());
  w->path_ = path;
  w->tmp_path_ = path + ".partial";
  w->num_cameras_ = rig.num_cameras();
  w->rig_ = rig;
  w->scene_ = options.scene;
  OMNI_ASSIGN_OR_RETURN(w->sink_, FileSink::Open(w->tmp_path_));
  w->writer_ = std::make_unique<McapWriter>(w->sink_.get(), options.mcap);
  OMNI_RETURN_IF_ERROR(w->writer_->Open());
  mcap::Attachment camchain;
  camchain.name = kRigAttachment;
  camchain.media_type = "application/x-yaml";
  camchain.data = ToKalibrCamchainYaml(rig);
  OMNI_RETURN_IF_ERROR(w->writer_->WriteAttachment(camchain));
  if (rig.imu) {
    mcap::Attachment imu;
    imu.name = kImuAttachment;
    imu.media_type = "application/x-yaml";
    imu.data = ToKalibrImuYaml(*rig.imu);
    OMNI_RETURN_IF_ERROR(w->writer_->WriteAttachment(imu));
  }
  return w;
}

std::unique_ptr<LogWriter> LogWriter::CreateStream(const Rig& rig, MessageObserver observer) {
  std::unique_ptr<LogWriter> w(new LogWriter());
  w->num_cameras_ = rig.num_cameras();
  w->rig_ = rig;
  w->observer_ = std::move(observer);
  w->static_written_ = true;  // A stream's owner sends the rig's /tf_static itself (latched, before any client).
  return w;
}

LogWriter::~LogWriter() {
  if (!closed_ && writer_) {
    // Not closed: leave the partial file (recoverable with `omni recover`) under its .partial name.
    (void)sink_->Flush(false);
  }
}

Result<uint16_t> LogWriter::Channel(const std::string& topic, const std::string& type_name, const std::string& schema) {
  auto it = channels_.find(topic);
  if (it != channels_.end()) return it->second;
  auto sit = schemas_.find(type_name);
  uint16_t schema_id;
  if (sit == schemas_.end()) {
    OMNI_ASSIGN_OR_RETURN(schema_id, writer_->AddSchema(type_name, ros2::kSchemaEncoding, schema));
    schemas_[type_name] = schema_id;
  } else {
    schema_id = sit->second;
  }
  OMNI_ASSIGN_OR_RETURN(const uint16_t id, writer_->AddChannel(topic, ros2::kMessageEncoding, schema_id));
  channels_[topic] = id;
  return id;
}

namespace {

template <typename T>
Status WriteRos(McapWriter& w, uint16_t channel, uint32_t* sequence, int64_t t_ns, const T& msg) {
  if (t_ns < 0) return InvalidArgumentError("negative timestamp " + std::to_string(t_ns));
  mcap::Message m;
  m.channel_id = channel;
  m.sequence = (*sequence)++;
  m.log_time = m.publish_time = static_cast<uint64_t>(t_ns);
  m.data = ros2::Encode(msg);
  return w.WriteMessage(m);
}

}  // namespace

template <typename T>
Status LogWriter::Write(const std::string& topic, int64_t t_ns, const T& msg) {
  OMNI_RETURN_IF_ERROR(BeforeMessage(t_ns));
  const auto& type = ros2::TypeOf<T>();
  if (!writer_) {  // A stream.
    if (t_ns < 0) return InvalidArgumentError("negative timestamp " + std::to_string(t_ns));
    observer_(topic, type, t_ns, ros2::Encode(msg));
    return Status::Ok();
  }
  OMNI_ASSIGN_OR_RETURN(const uint16_t ch, Channel(topic, type.name, type.schema));
  return WriteRos(*writer_, ch, &sequence_[ch], t_ns, msg);
}

Status LogWriter::BeforeMessage(int64_t t_ns) {
  if (!scene_ || static_written_) return Status::Ok();
  static_written_ = true;  // Before the write: Write() comes back here.
  ros2::TFMessage tf = RigStaticTransforms(rig_, std::max<int64_t>(t_ns, 0));
  for (const auto& [parent, child, T] : extra_static_) tf.transforms.push_back(MakeTransform(std::max<int64_t>(t_ns, 0), parent, child, T));
  if (tf.transforms.empty()) return Status::Ok();
  return Write(kTfStaticTopic, std::max<int64_t>(t_ns, 0), tf);
}

Status LogWriter::AddToPath(const std::string& path_topic, const std::string& frame_id, int64_t t_ns, const SE3& T) {
  if (!scene_) return Status::Ok();
  std::unique_ptr<PathBuilder>& path = paths_[path_topic];
  if (!path) path = std::make_unique<PathBuilder>(frame_id);
  if (!path->Add(t_ns, T)) return Status::Ok();
  return Write(path_topic, t_ns, path->Message());
}

Status LogWriter::WriteFrameSet(const FrameSet& set) {
  if (static_cast<int>(set.images.size()) != num_cameras_) {
    return InvalidArgumentError("frame set at " + std::to_string(set.t_ns) + " ns has " + std::to_string(set.images.size()) + " camera slots, the rig has " +
                                std::to_string(num_cameras_));
  }
  if (set.t_ns < 0) return InvalidArgumentError("negative timestamp " + std::to_string(set.t_ns));
  OMNI_RETURN_IF_ERROR(BeforeMessage(set.t_ns));
  for (int c = 0; c < num_cameras_; ++c) {
    if (!set.images[c]) continue;
    const CameraImage& img = *set.images[c];
    if (scene_ && rig_.cameras[c].model) {
      if (std::optional<ros2::CameraInfo> info = CameraInfoFor(*rig_.cameras[c].model, set.t_ns, CameraFrame(c))) {
        OMNI_RETURN_IF_ERROR(Write(CameraInfoTopic(c), set.t_ns, *info));
      }
    }
    if (!writer_) continue;  // A stream sends previews of the images, not the images.
    if (img.data.size() != static_cast<size_t>(img.step) * img.height) {
      return InvalidArgumentError("camera " + std::to_string(c) + " image: " + std::to_string(img.data.size()) + " bytes for " + std::to_string(img.height) +
                                  " rows of " + std::to_string(img.step));
    }
    ros2::Image msg;
    msg.header.stamp = ros2::TimeFromNs(set.t_ns);
    msg.header.frame_id = CameraFrame(c);
    msg.height = static_cast<uint32_t>(img.height);
    msg.width = static_cast<uint32_t>(img.width);
    msg.encoding = img.encoding;
    msg.step = img.step;
    const auto& type = ros2::TypeOf<ros2::Image>();
    OMNI_ASSIGN_OR_RETURN(const uint16_t ch, Channel(CameraTopic(c), type.name, type.schema));
    // The pixels go straight into the chunk (one copy; images are most of a log's bytes).
    const std::string head = ros2::EncodeImageHead(msg, img.data.size());
    const uint64_t t = static_cast<uint64_t>(set.t_ns);
    OMNI_RETURN_IF_ERROR(writer_->WriteMessage(ch, sequence_[ch]++, t, t, head.size() + img.data.size(), [&](char* dst) {
      std::copy(head.begin(), head.end(), dst);
      std::copy(img.data.begin(), img.data.end(), dst + head.size());
    }));
  }
  return Status::Ok();
}

ros2::Imu ImuMessage(const ImuSample& s) {
  ros2::Imu msg;
  msg.header.stamp = ros2::TimeFromNs(s.t_ns);
  msg.header.frame_id = kImuFrame;
  msg.orientation_covariance[0] = -1.0;  // No orientation estimate.
  msg.angular_velocity = {s.gyro.x(), s.gyro.y(), s.gyro.z()};
  msg.linear_acceleration = {s.accel.x(), s.accel.y(), s.accel.z()};
  return msg;
}

Status LogWriter::WriteImu(const ImuSample& s) { return Write(kImuTopic, s.t_ns, ImuMessage(s)); }

Status LogWriter::WritePose(const std::string& topic, int64_t t_ns, const SE3& T, const std::string& frame_id) {
  ros2::PoseStamped msg;
  msg.header.stamp = ros2::TimeFromNs(t_ns);
  msg.header.frame_id = frame_id;
  msg.pose = ToRosPose(T);
  OMNI_RETURN_IF_ERROR(Write(topic, t_ns, msg));
  return topic == kMocapTopic ? AddToPath(kMocapPathTopic, frame_id, t_ns, T) : Status::Ok();
}

Status LogWriter::WriteTimeReference(const std::string& topic, int64_t t_ns, int64_t ref_ns, const std::string& source) {
  ros2::TimeReference msg;
  msg.header.stamp = ros2::TimeFromNs(t_ns);
  msg.time_ref = ros2::TimeFromNs(ref_ns);
  msg.source = source;
  return Write(topic, t_ns, msg);
}

Status LogWriter::WriteOdometry(const std::string& topic, int64_t t_ns, const SE3& T, const Eigen::Vector3d& v_world, const Eigen::Vector3d& omega_body,
                                const std::string& frame_id, const std::string& child_frame_id) {
  ros2::Odometry msg;
  msg.header.stamp = ros2::TimeFromNs(t_ns);
  msg.header.frame_id = frame_id;
  msg.child_frame_id = child_frame_id;
  msg.pose.pose = ToRosPose(T);
  // nav_msgs/Odometry's twist is in the child frame.
  const Eigen::Vector3d v_body = T.rotation().transpose() * v_world;
  msg.twist.twist.linear = {v_body.x(), v_body.y(), v_body.z()};
  msg.twist.twist.angular = {omega_body.x(), omega_body.y(), omega_body.z()};
  OMNI_RETURN_IF_ERROR(Write(topic, t_ns, msg));
  if (!scene_ || topic != kVioOdometryTopic) return Status::Ok();
  // The estimate as the frame tree's world -> imu, and its trajectory so far.
  OMNI_RETURN_IF_ERROR(WriteTransform(kTfTopic, t_ns, frame_id, child_frame_id, T));
  return AddToPath(kVioPathTopic, frame_id, t_ns, T);
}

Status LogWriter::WritePointCloud(const std::string& topic, int64_t t_ns, const std::vector<Eigen::Vector3f>& points, const std::vector<float>& scalars,
                                  const std::string& scalar_name, const std::string& frame_id) {
  if (!scalars.empty() && scalars.size() != points.size()) {
    return InvalidArgumentError(topic + ": " + std::to_string(scalars.size()) + " scalars for " + std::to_string(points.size()) + " points");
  }
  ros2::PointCloud2 msg;
  msg.header.stamp = ros2::TimeFromNs(t_ns);
  msg.header.frame_id = frame_id;
  msg.height = 1;
  msg.width = static_cast<uint32_t>(points.size());
  msg.fields = {{"x", 0, ros2::PointField::kFloat32, 1}, {"y", 4, ros2::PointField::kFloat32, 1}, {"z", 8, ros2::PointField::kFloat32, 1}};
  if (!scalars.empty()) msg.fields.push_back({scalar_name, 12, ros2::PointField::kFloat32, 1});
  msg.point_step = scalars.empty() ? 12 : 16;
  msg.row_step = msg.point_step * msg.width;
  msg.data.resize(static_cast<size_t>(msg.row_step));
  for (size_t i = 0; i < points.size(); ++i) {
    std::memcpy(msg.data.data() + i * msg.point_step, points[i].data(), 12);
    if (!scalars.empty()) std::memcpy(msg.data.data() + i * msg.point_step + 12, &scalars[i], 4);
  }
  return WritePointCloud2(topic, t_ns, msg);
}

Status LogWriter::WritePointCloud2(const std::string& topic, int64_t t_ns, const ros2::PointCloud2& msg) {
  if (msg.data.size() != static_cast<size_t>(msg.row_step) * msg.height || msg.row_step < msg.point_step * msg.width) {
    return InvalidArgumentError(topic + ": PointCloud2 data size does not match its steps");
  }
  return Write(topic, t_ns, msg);
}

Status LogWriter::AddStaticTransform(const std::string& parent, const std::string& child, const SE3& T) {
  if (static_written_) return FailedPreconditionError("/tf_static is written already: add static transforms before the first message");
  extra_static_.emplace_back(parent, child, T);
  return Status::Ok();
}

Status LogWriter::WriteVector3(const std::string& topic, int64_t t_ns, const Eigen::Vector3d& v, const std::string& frame_id) {
  ros2::Vector3Stamped msg;
  msg.header.stamp = ros2::TimeFromNs(t_ns);
  msg.header.frame_id = frame_id;
  msg.vector = {v.x(), v.y(), v.z()};
  return Write(topic, t_ns, msg);
}

Status LogWriter::WriteTransform(const std::string& topic, int64_t t_ns, const std::string& parent, const std::string& child, const SE3& T) {
  ros2::TFMessage tf;
  tf.transforms.push_back(MakeTransform(t_ns, parent, child, T));
  return Write(topic, t_ns, tf);
}

Status LogWriter::WriteDiagnostics(int64_t t_ns, const ros2::DiagnosticArray& msg) { return Write(kDiagnosticsTopic, t_ns, msg); }

Status LogWriter::WriteMetadata(const std::string& name, const mcap::StringMap& values) {
  return writer_ ? writer_->WriteMetadata(mcap::Metadata{name, values}) : Status::Ok();
}

Status LogWriter::Close() {
  if (closed_) return Status::Ok();
  closed_ = true;
  for (auto& [topic, path] : paths_) {  // The whole trajectories, as the last of their messages.
    if (path->Finish()) OMNI_RETURN_IF_ERROR(Write(topic, path->last_t_ns(), path->Message()));
  }
  if (!writer_) return Status::Ok();
  OMNI_RETURN_IF_ERROR(writer_->Close());
  if (std::rename(tmp_path_.c_str(), path_.c_str()) != 0) {
    return IoError("cannot move '" + tmp_path_ + "' to '" + path_ + "'");
  }
  return Status::Ok();
}

// --- Reader -------------------------------------------------------------------------------------

std::string LogReader::Damage() const {
  // A file without a summary is valid MCAP when it ends in its footer and every record reads (a
  // writer may leave the summary out): only what the reader found wrong makes it damaged.
  if (reader_->problems().empty()) return "";
  std::string d;
  if (!reader_->used_summary()) d = "it has no summary (cut off: a crash, a full disk or a copy that did not finish)";
  for (const std::string& p : reader_->problems()) {
    if (d.size() > 600) {
      d += "; ...";
      break;
    }
    d += (d.empty() ? "" : "; ") + p;
  }
  return d;
}

std::pair<int64_t, int64_t> LogReader::MessageSpan() const {
  if (reader_->used_summary() && reader_->statistics() && reader_->statistics()->message_count > 0) {
    return {static_cast<int64_t>(reader_->statistics()->message_start_time), static_cast<int64_t>(reader_->statistics()->message_end_time)};
  }
  bool any = false;
  uint64_t first = 0, last = 0;
  for (const mcap::ChunkIndex& c : reader_->chunk_indexes()) {
    first = any ? std::min(first, c.message_start_time) : c.message_start_time;
    last = any ? std::max(last, c.message_end_time) : c.message_end_time;
    any = true;
  }
  return {static_cast<int64_t>(first), static_cast<int64_t>(last)};
}

Status CheckLogIntact(const LogReader& reader, const std::string& path, bool allow_damaged) {
  const std::string damage = reader.Damage();
  if (damage.empty()) return Status::Ok();
  const auto [first, last] = reader.MessageSpan();
  const std::string what = fmt::format("the log is damaged: {}; its readable messages span {:.3f} s", damage, (last - first) * 1e-9);
  if (allow_damaged) {
    LogWarning("{}: {} (--allow-damaged: processing what can be read)", path, what);
    return Status::Ok();
  }
  // The caller names the log (the error's context).
  return FailedPreconditionError(
      fmt::format("{}. Results from it would silently miss what was lost. Repair it first: `omni recover {} --out REPAIRED.mcap` (it says what "
                  "was saved and lost), then use REPAIRED.mcap; or pass --allow-damaged to process what can be read",
                  what, path));
}

Result<std::unique_ptr<LogReader>> LogReader::Open(const std::string& path, const LogReaderOptions& options) {
  std::unique_ptr<LogReader> r(new LogReader());
  r->options_ = options;
  OMNI_ASSIGN_OR_RETURN(r->source_, FileSource::Open(path));
  Result<std::unique_ptr<McapIndexedReader>> reader = McapIndexedReader::Open(r->source_.get());
  if (!reader.ok()) return reader.status();
  r->reader_ = std::move(reader).value();
  const mcap::AttachmentIndex* camchain = nullptr;
  const mcap::AttachmentIndex* imu = nullptr;
  for (const auto& a : r->reader_->attachment_indexes()) {
    if (a.name == kRigAttachment) camchain = &a;
    if (a.name == kImuAttachment) imu = &a;
  }
  if (camchain != nullptr) {
    Result<mcap::Attachment> att = r->reader_->ReadAttachment(*camchain);
    if (!att.ok()) {
      r->rig_ = att.status().WithContext(path);
    } else {
      r->rig_ = ParseKalibrCamchain(att->data, path + ":" + kRigAttachment);
      if (r->rig_.ok() && imu != nullptr) {
        Result<mcap::Attachment> imu_att = r->reader_->ReadAttachment(*imu);
        if (imu_att.ok()) {
          Result<ImuNoise> noise = ParseKalibrImu(imu_att->data, path + ":" + kImuAttachment);
          if (noise.ok()) r->rig_->imu = *noise;
        }
      }
    }
  } else {
    r->rig_ = NotFoundError(path + ": no '" + kRigAttachment + "' attachment (not an OmniKit log?)");
  }
  return r;
}

int LogReader::num_cameras() const {
  if (rig_.ok()) return rig_->num_cameras();
  int n = 0;
  for (const auto& [id, c] : reader_->channels()) n = std::max(n, CameraIndexOfTopic(c.topic) + 1);
  return n;
}

void SkippedMessages::Add(SkippedMessage m) {
  ++count;
  if (first.size() < kKept) first.push_back(std::move(m));
}

std::string SkippedMessages::Summary() const {
  if (count == 0) return "";
  std::string s = fmt::format("{} message{} skipped (did not decode; --strict stops at the first):", count, count == 1 ? "" : "s");
  for (const SkippedMessage& m : first) s += fmt::format("\n  {} at log time {} s: {}", m.topic, FormatNsAsSeconds(m.log_time_ns), m.reason);
  if (static_cast<size_t>(count) > first.size()) s += fmt::format("\n  ... and {} more", count - static_cast<int>(first.size()));
  return s;
}

namespace {

// Frame sets out of image messages in log-time order, and the other messages (IMU, poses) around
// them: a set is closed by the first image of a later stamp; a message later than the open set's
// stamp but inside the mismatch window waits for it (the set comes first, as its trigger did).
class FrameSetAssembler {
 public:
  using Other = std::variant<ImuSample, std::pair<std::string, StampedPose>>;
  FrameSetAssembler(const LogReader::Callbacks& cb, int num_cams, int64_t mismatch_window_ns) : cb_(cb), num_cams_(num_cams), window_ns_(mismatch_window_ns) {}

  Status Image(int cam, int64_t t, CameraImage image) {
    if (open_ && t == open_->t_ns) {
      if (open_->images[cam]) {
        open_->integrity = FrameSet::Integrity::kMismatched;  // Two images of one camera.
      } else {
        open_->images[cam] = std::move(image);
      }
      return Status::Ok();
    }
    const bool mismatch = open_ && t > open_->t_ns && t - open_->t_ns < window_ns_;
    if (mismatch) open_->integrity = FrameSet::Integrity::kMismatched;
    OMNI_RETURN_IF_ERROR(Close());
    open_ = FrameSet{};
    open_->t_ns = t;
    open_->images.resize(num_cams_);
    open_->images[cam] = std::move(image);
    if (mismatch) open_->integrity = FrameSet::Integrity::kMismatched;
    return Status::Ok();
  }

  Status Message(int64_t t, Other o) {
    if (open_ && t > open_->t_ns) {
      if (t - open_->t_ns < window_ns_) {
        held_.push_back(std::move(o));
        return Status::Ok();
      }
      OMNI_RETURN_IF_ERROR(Close());
    }
    return Deliver(o);
  }

  // The open set (flagged incomplete when a camera is missing), then what waited for it.
  Status Close() {
    if (open_) {
      if (open_->integrity == FrameSet::Integrity::kComplete) {
        for (const auto& img : open_->images) {
          if (!img) open_->integrity = FrameSet::Integrity::kIncomplete;
        }
      }
      if (cb_.on_frame_set) OMNI_RETURN_IF_ERROR(cb_.on_frame_set(*open_));
      open_.reset();
    }
    for (const Other& o : held_) OMNI_RETURN_IF_ERROR(Deliver(o));
    held_.clear();
    return Status::Ok();
  }

 private:
  Status Deliver(const Other& o) {
    if (auto* imu = std::get_if<ImuSample>(&o)) return cb_.on_imu ? cb_.on_imu(*imu) : Status::Ok();
    const auto& pose = std::get<std::pair<std::string, StampedPose>>(o);
    return cb_.on_pose ? cb_.on_pose(pose.first, pose.second) : Status::Ok();
  }

  const LogReader::Callbacks& cb_;
  const int num_cams_;
  const int64_t window_ns_;
  std::optional<FrameSet> open_;
  std::vector<Other> held_;
};

CameraImage ToCameraImage(ros2::Image&& img) {
  CameraImage out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.encoding = std::move(img.encoding);
  out.step = img.step;
  out.data = std::move(img.data);
  return out;
}

}  // namespace

McapIndexedReader::MessageFilter LogReader::Filter(const Callbacks& cb, int64_t start_ns, int64_t end_ns, bool* nothing) const {
  McapIndexedReader::MessageFilter filter;
  filter.start_time = static_cast<uint64_t>(std::max<int64_t>(start_ns, 0));
  filter.end_time = static_cast<uint64_t>(end_ns);
  *nothing = false;
  // Only the topics somebody listens to are read (a pose-only pass skips the images).
  if (!cb.on_frame_set || !cb.on_imu || !cb.on_pose) {
    for (const auto& [id, c] : reader_->channels()) {
      const bool cam = CameraIndexOfTopic(c.topic) >= 0, imu = c.topic == kImuTopic;
      if ((cam && cb.on_frame_set) || (imu && cb.on_imu) || (!cam && !imu && (cb.on_pose || cb.on_transform))) filter.topics.insert(c.topic);
    }
    *nothing = filter.topics.empty();
  }
  return filter;
}

Status LogReader::Read(const Callbacks& cb, int64_t start_ns, int64_t end_ns) const {
  const int num_cams = num_cameras();
  bool nothing = false;
  const McapIndexedReader::MessageFilter filter = Filter(cb, start_ns, end_ns, &nothing);
  if (nothing) return Status::Ok();
  FrameSetAssembler sets(cb, num_cams, options_.mismatch_window_ns);
  // An undecodable message: the error (strict) or skipped and counted.
  int warned = 0;
  const auto undecodable = [&](const mcap::Channel& ch, const mcap::Message& m, const Status& why) -> Status {
    const int64_t t = static_cast<int64_t>(m.log_time);
    if (options_.strict) return why.WithContext(ch.topic + " at log time " + FormatNsAsSeconds(t) + " s");
    if (warned++ < static_cast<int>(SkippedMessages::kKept))
      LogWarning("{} at log time {} s: skipped, it does not decode: {}", ch.topic, FormatNsAsSeconds(t), why.message());
    if (cb.skipped != nullptr) cb.skipped->Add({ch.topic, t, why.message()});
    return Status::Ok();
  };
  OMNI_RETURN_IF_ERROR(reader_->ReadMessages(filter, [&](const mcap::Channel& ch, const mcap::Message& m) -> Status {
    const int cam = CameraIndexOfTopic(ch.topic);
    if (cam >= 0 && cam < num_cams) {
      Result<ros2::Image> img = ros2::Decode<ros2::Image>(m.data);
      if (!img.ok()) return undecodable(ch, m, img.status());
      const int64_t t = ros2::TimeToNs(img->header.stamp);
      return sets.Image(cam, t, ToCameraImage(std::move(img).value()));
    }
    if (ch.topic == kImuTopic) {
      Result<ImuSample> s = DecodeImuMessage(ros2::TypeOf<ros2::Imu>().name, m.data);
      if (!s.ok()) return undecodable(ch, m, s.status());
      return sets.Message(s->t_ns, *s);
    }
    const auto schema = reader_->schemas().find(ch.schema_id);
    const std::string type = schema == reader_->schemas().end() ? "" : schema->second.name;
    if (IsPoseType(type)) {  // PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped.
      Result<StampedPose> sp = DecodePoseMessage(type, m.data);
      if (!sp.ok()) return undecodable(ch, m, sp.status());
      return sets.Message(sp->t_ns, std::make_pair(ch.topic, *sp));
    }
    if (IsTfType(type) && cb.on_transform) {
      Result<std::vector<BagTransform>> tf = DecodeTfMessage(type, m.data);
      if (!tf.ok()) return undecodable(ch, m, tf.status());
      for (const BagTransform& t : *tf) OMNI_RETURN_IF_ERROR(cb.on_transform(ch.topic, t.parent, t.child, t.pose));
      return Status::Ok();
    }
    return Status::Ok();  // Other topics are not the kernels' business.
  }));
  return sets.Close();
}

}  // namespace omni::formats
