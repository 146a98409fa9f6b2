#pragma once
// The rig as a live Foxglove stream (`omni record --view`, `omni live --view`): the four cameras as
// sensor_msgs/CompressedImage JPEG previews (/cam<N>/image_raw/compressed, reduced rate and
// size, encoded on the stream's own thread), the IMU, /tf_static, /diagnostics, and through
// results() every message a results log would hold (odometry, /tf, paths, tracks, clouds: the
// same CDR bytes), the world cloud decimated. Every input returns at once: what the stream
// cannot take is dropped and counted, never waited for.
//
//   OMNI_ASSIGN_OR_RETURN(auto view, RigStream::Start(rig, options));
//   run.on_frame_set = [&](auto fs) { view->FrameSet(fs); ... };

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "omni/core/rig.h"
#include "omni/formats/log.h"
#include "omni/formats/ros2_messages.h"
#include "omni/viewer/server.h"

namespace omni::viewer {

struct StreamOptions {
  ServerOptions server;
  double preview_hz = 4;          // Camera previews per second (each camera).
  int preview_width = 320;        // Pixels; the height keeps the aspect.
  int jpeg_quality = 70;          // 1..100.
  double imu_hz = 100;            // The IMU decimated to this rate (0: every sample).
  size_t map_max_points = 50000;  // /map/points subsampled to at most this many points.
  Status Validate() const;
};

struct StreamStats {
  ServerStats server;
  uint64_t previews = 0;          // JPEG frames published.
  uint64_t previews_skipped = 0;  // A frame set that came while the last one was still encoding.
};

class RigStream {
 public:
  static Result<std::unique_ptr<RigStream>> Start(const Rig& rig, const StreamOptions& o);
  ~RigStream();

  // Any thread; never blocks on the stream.
  void Imu(const formats::ImuSample& s);
  void FrameSet(std::shared_ptr<const formats::FrameSet> fs);
  void Diagnostics(int64_t t_ns, const formats::ros2::DiagnosticArray& d);
  // A results log's writer that streams instead (LogWriter::CreateStream); its caller serializes
  // the calls (live's ResultsWriter does, under the results log's mutex).
  formats::LogWriter* results() { return results_.get(); }

  StreamStats stats() const;
  std::string url() const { return server_->url(); }
  void Stop();

 private:
  RigStream() = default;
  uint32_t Advertise(const std::string& topic, const formats::ros2::MessageType& type);
  void Send(const std::string& topic, const formats::ros2::MessageType& type, int64_t t_ns, std::string_view cdr);
  void EncodeLoop();

  StreamOptions o_;
  int num_cameras_ = 0;
  std::unique_ptr<FoxgloveServer> server_;
  std::unique_ptr<formats::LogWriter> results_;
  std::mutex channels_mu_;
  std::map<std::string, uint32_t> channels_;  // topic -> server channel
  int64_t next_imu_ns_ = 0;                   // Guarded by channels_mu_.
  // The preview thread's slot: the newest frame set due for a preview.
  std::mutex mu_;
  std::condition_variable cv_;
  std::shared_ptr<const formats::FrameSet> slot_;
  int64_t next_preview_ns_ = 0;
  bool stop_ = false;
  uint64_t previews_ = 0, skipped_ = 0;
  std::thread encoder_;
};

}  // namespace omni::viewer
