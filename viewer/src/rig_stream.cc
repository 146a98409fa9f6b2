#include "omni/viewer/rig_stream.h"

#include <algorithm>
#include <cstring>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "omni/core/logging.h"
#include "omni/formats/scene_messages.h"

namespace omni::viewer {

Status StreamOptions::Validate() const {
  if (!(preview_hz > 0 && preview_hz <= 30)) return InvalidArgumentError(fmt::format("view preview_hz {} must be in (0, 30]", preview_hz));
  if (preview_width < 16 || preview_width > 4096) return InvalidArgumentError(fmt::format("view preview_width {} must be in [16, 4096]", preview_width));
  if (jpeg_quality < 1 || jpeg_quality > 100) return InvalidArgumentError(fmt::format("view jpeg_quality {} must be in [1, 100]", jpeg_quality));
  if (imu_hz < 0) return InvalidArgumentError(fmt::format("view imu_hz {} must be >= 0", imu_hz));
  return Status::Ok();
}

Result<std::unique_ptr<RigStream>> RigStream::Start(const Rig& rig, const StreamOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::unique_ptr<RigStream> s(new RigStream());
  s->o_ = o;
  s->num_cameras_ = rig.num_cameras();
  OMNI_ASSIGN_OR_RETURN(s->server_, FoxgloveServer::Start(o.server));
  RigStream* self = s.get();
  s->results_ = formats::LogWriter::CreateStream(
      rig, [self](const std::string& topic, const formats::ros2::MessageType& type, int64_t t, std::string_view cdr) { self->Send(topic, type, t, cdr); });
  // Every channel advertised now, so that a client subscribes before the first message of each.
  namespace ros2 = formats::ros2;
  const std::pair<std::string, const ros2::MessageType*> known[] = {
      {formats::kImuTopic, &ros2::TypeOf<ros2::Imu>()},
      {formats::kVioOdometryTopic, &ros2::TypeOf<ros2::Odometry>()},
      {formats::kVioImuOdometryTopic, &ros2::TypeOf<ros2::Odometry>()},
      {formats::kTfTopic, &ros2::TypeOf<ros2::TFMessage>()},
      {formats::kVioGyroBiasTopic, &ros2::TypeOf<ros2::Vector3Stamped>()},
      {formats::kVioAccelBiasTopic, &ros2::TypeOf<ros2::Vector3Stamped>()},
      {formats::kVioPathTopic, &ros2::TypeOf<ros2::Path>()},
      {formats::kVioTracksTopic, &ros2::TypeOf<ros2::PointCloud2>()},
      {formats::kVioLandmarksTopic, &ros2::TypeOf<ros2::PointCloud2>()},
      {formats::kDepthPointsTopic, &ros2::TypeOf<ros2::PointCloud2>()},
      {formats::kMapPointsTopic, &ros2::TypeOf<ros2::PointCloud2>()},
      {formats::kDiagnosticsTopic, &ros2::TypeOf<ros2::DiagnosticArray>()},
  };
  for (const auto& [topic, type] : known) s->Advertise(topic, *type);
  for (int c = 0; c < rig.num_cameras(); ++c) s->Advertise(formats::CameraTopic(c) + "/compressed", ros2::TypeOf<ros2::CompressedImage>());
  // The rig's frame tree now (latched: every client that subscribes later gets it).
  const formats::ros2::TFMessage tf = formats::RigStaticTransforms(rig, 0);
  if (!tf.transforms.empty()) s->Send(formats::kTfStaticTopic, formats::ros2::TypeOf<formats::ros2::TFMessage>(), 0, formats::ros2::Encode(tf));
  s->encoder_ = std::thread([self] { self->EncodeLoop(); });
  return s;
}

RigStream::~RigStream() { Stop(); }

uint32_t RigStream::Advertise(const std::string& topic, const formats::ros2::MessageType& type) {
  std::lock_guard<std::mutex> l(channels_mu_);
  auto it = channels_.find(topic);
  if (it == channels_.end()) {
    it = channels_.emplace(topic, server_->AddChannel(topic, type.name, type.schema, "cdr", "ros2msg", topic == formats::kTfStaticTopic)).first;
  }
  return it->second;
}

void RigStream::Send(const std::string& topic, const formats::ros2::MessageType& type, int64_t t_ns, std::string_view cdr) {
  const uint32_t ch = Advertise(topic, type);
  if (topic == formats::kMapPointsTopic) {  // The world cloud subsampled for the wire.
    Result<formats::ros2::PointCloud2> c = formats::ros2::Decode<formats::ros2::PointCloud2>(cdr);
    if (c.ok() && c->height == 1 && c->width > o_.map_max_points && c->point_step > 0) {
      const size_t step = (c->width + o_.map_max_points - 1) / o_.map_max_points;
      std::vector<uint8_t> kept;
      kept.reserve(c->point_step * (c->width / step + 1));
      for (size_t i = 0; i < c->width; i += step) kept.insert(kept.end(), c->data.begin() + i * c->point_step, c->data.begin() + (i + 1) * c->point_step);
      c->width = static_cast<uint32_t>(kept.size() / c->point_step);
      c->row_step = c->width * c->point_step;
      c->data = std::move(kept);
      server_->Publish(ch, t_ns, formats::ros2::Encode(*c));
      return;
    }
  }
  server_->Publish(ch, t_ns, std::string(cdr));
}

void RigStream::Imu(const formats::ImuSample& s) {
  {
    std::lock_guard<std::mutex> l(channels_mu_);
    if (o_.imu_hz > 0) {
      if (s.t_ns < next_imu_ns_) return;
      next_imu_ns_ = s.t_ns + static_cast<int64_t>(1e9 / o_.imu_hz) - 1'000'000;  // 1 ms slack: a 500 Hz IMU at 100 Hz is every 5th.
    }
  }
  Send(formats::kImuTopic, formats::ros2::TypeOf<formats::ros2::Imu>(), s.t_ns, formats::ros2::Encode(formats::ImuMessage(s)));
}

void RigStream::Diagnostics(int64_t t_ns, const formats::ros2::DiagnosticArray& d) {
  Send(formats::kDiagnosticsTopic, formats::ros2::TypeOf<formats::ros2::DiagnosticArray>(), t_ns, formats::ros2::Encode(d));
}

void RigStream::FrameSet(std::shared_ptr<const formats::FrameSet> fs) {
  std::lock_guard<std::mutex> l(mu_);
  if (fs->t_ns < next_preview_ns_) return;
  if (slot_) ++skipped_;  // The encoder is behind: the newer set replaces the waiting one.
  slot_ = std::move(fs);
  next_preview_ns_ = slot_->t_ns + static_cast<int64_t>(1e9 / o_.preview_hz) - 5'000'000;
  cv_.notify_one();
}

void RigStream::EncodeLoop() {
  LowerThisThreadsPriority();
  const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, o_.jpeg_quality};
  bool warned = false;
  for (;;) {
    std::shared_ptr<const formats::FrameSet> fs;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait(l, [&] { return stop_ || slot_; });
      if (stop_) return;
      fs = std::move(slot_);
      slot_.reset();
    }
    for (size_t c = 0; c < fs->images.size(); ++c) {
      if (!fs->images[c]) continue;
      const formats::CameraImage& img = *fs->images[c];
      const int type = img.encoding == "mono8" ? CV_8UC1 : (img.encoding == "rgb8" || img.encoding == "bgr8") ? CV_8UC3 : -1;
      if (type < 0 || img.data.size() < static_cast<size_t>(img.step) * img.height) {
        if (!warned) LogWarning("view: camera {}'s {} images have no preview (mono8, rgb8 and bgr8 do)", c, img.encoding);
        warned = true;
        continue;
      }
      const cv::Mat src(img.height, img.width, type, const_cast<uint8_t*>(img.data.data()), img.step);
      cv::Mat small;
      const int w = std::min(o_.preview_width, img.width);
      cv::resize(src, small, cv::Size(w, std::max(1, img.height * w / img.width)), 0, 0, cv::INTER_AREA);
      if (img.encoding == "rgb8") cv::cvtColor(small, small, cv::COLOR_RGB2BGR);
      formats::ros2::CompressedImage msg;
      msg.header.stamp = formats::ros2::TimeFromNs(fs->t_ns);
      msg.header.frame_id = formats::CameraFrame(static_cast<int>(c));
      msg.format = "jpeg";
      std::vector<uchar> jpeg;
      if (!cv::imencode(".jpg", small, jpeg, params)) continue;
      msg.data.assign(jpeg.begin(), jpeg.end());
      Send(formats::CameraTopic(static_cast<int>(c)) + "/compressed", formats::ros2::TypeOf<formats::ros2::CompressedImage>(), fs->t_ns,
           formats::ros2::Encode(msg));
    }
    std::lock_guard<std::mutex> l(mu_);
    ++previews_;
  }
}

StreamStats RigStream::stats() const {
  StreamStats s;
  s.server = server_->stats();
  std::lock_guard<std::mutex> l(const_cast<std::mutex&>(mu_));
  s.previews = previews_;
  s.previews_skipped = skipped_;
  return s;
}

void RigStream::Stop() {
  {
    std::lock_guard<std::mutex> l(mu_);
    if (stop_) return;
    stop_ = true;
    cv_.notify_one();
  }
  if (encoder_.joinable()) encoder_.join();
  server_->Stop();
}

}  // namespace omni::viewer
