#pragma once
// The live pipeline's stages (internal to omni::live). Each stage owns its data and its thread;
// what another thread reads of it goes through a method that takes the stage's own mutex (or an
// atomic). No stage holds its mutex across I/O, so the recorder's capture callbacks, which take
// only VioStage's queue mutex, never wait for a link, a file or a kernel.
//
//   source (replay / capture) --> VioStage --poses--> DepthStage (kernel + WorldMap)
//                                    |                     |
//                                    +--> OdometrySink     +--> ResultsWriter
//                                    +--> ResultsWriter
//   StatusReporter reads the stages' figures once per status_interval_s.
#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "omni/depth/mapping.h"
#include "omni/formats/log.h"
#include "omni/formats/trajectory_io.h"
#include "omni/live/live.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/mavlink_link.h"
#include "omni/recorder/record_writer.h"
#include "omni/vio/pipeline.h"

namespace omni::viewer {
class RigStream;
}  // namespace omni::viewer

namespace omni::live::internal {

// One item of the source: an IMU sample or a frame set, and when the source had it (the live
// clock's "now" for that data).
struct SourceItem {
  std::optional<formats::ImuSample> imu;
  std::shared_ptr<const formats::FrameSet> frame;
  int64_t available_ns = 0;
  int64_t t_ns() const { return frame ? frame->t_ns : imu->t_ns; }
};

// Percentiles of latencies over the whole run and over the window since the last status.
class Latencies {
 public:
  void Add(double ms);
  LatencyStats Window();  // Since the last call (and restarts the window).
  LatencyStats All() const;

 private:
  std::vector<double> window_, all_;
};

// The first failure of any stage. Setting it wakes every stage that registered its queue's
// mutex and condition, so a stage blocked on its queue sees it. Never set with a stage's mutex held.
class FailureLatch {
 public:
  void Set(const Status& s, const std::string& stage);
  bool failed() const { return failed_.load(); }
  Status status() const;
  void WakeOnFailure(std::mutex* mu, std::condition_variable* cv);  // Before the stages start.

 private:
  mutable std::mutex mu_;
  Status first_ = Status::Ok();
  std::atomic<bool> failed_{false};
  std::vector<std::pair<std::mutex*, std::condition_variable*>> wakers_;
};

// Warnings for the next status line, from any thread.
class WarningBoard {
 public:
  void Add(std::string w);
  std::vector<std::string> Take();

 private:
  std::mutex mu_;
  std::vector<std::string> warnings_;
};

// The results: into the results log (--out-log) and into the recording (--record, through the
// recorder's writer, which counts what it has to drop). Called from the VIO and the depth threads.
class ResultsWriter {
 public:
  // `view` (may be null): a live view that gets every result as well (its results() writer).
  static Result<std::unique_ptr<ResultsWriter>> Create(const std::string& out_log, const std::string& record_out, const Rig& rig,
                                                       viewer::RigStream* view = nullptr);
  // Whether results go anywhere (the feature tracks are kept only then).
  bool enabled() const { return enabled_; }
  void SetRecording(recorder::RecordWriter* w) { recording_ = w; }
  recorder::RecordWriter* recording() const { return recording_.load(); }
  // `write` owns what it writes (it may run later, on the recorder's writer thread).
  Status Write(size_t bytes, const recorder::RecordWriter::ResultFn& write);
  // The run's figures as metadata "omni_live", then the results log closed.
  Status Close(const std::map<std::string, std::string>& metadata);

 private:
  bool enabled_ = false;
  std::atomic<recorder::RecordWriter*> recording_{nullptr};
  std::mutex mu_;  // The results log and the view's writer.
  std::unique_ptr<formats::LogWriter> log_;
  viewer::RigStream* view_ = nullptr;
};

// The live status as diagnostic_msgs/DiagnosticArray (/diagnostics: the results log, the view).
formats::ros2::DiagnosticArray LiveDiagnostics(const LiveStatus& st, int64_t t_ns);

// ODOMETRY over MAVLink (udp: / serial:), and the TIMESYNC responder on the data's clock.
// Send() and Reinitialized() are the VIO thread's; the counts are atomics for the status thread.
class OdometrySink {
 public:
  static Result<std::unique_ptr<OdometrySink>> Open(const LiveOptions& o);  // No link with o.mavlink "".
  void Send(const vio::NavState& s);
  void Reinitialized() { ++reset_counter_; }
  void StartTimesync(std::function<int64_t()> data_clock);
  uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }
  uint64_t errors() const { return errors_.load(std::memory_order_relaxed); }
  // Stops the responder (its count is final then) and returns the requests answered.
  uint64_t StopTimesync();

 private:
  explicit OdometrySink(const LiveOptions& o) : o_(o) {}
  const LiveOptions& o_;
  std::unique_ptr<recorder::MavlinkLink> link_;
  uint8_t reset_counter_ = 0, seq_ = 0;
  std::atomic<uint64_t> sent_{0}, errors_{0};
};

// ODOMETRY from a VIO state (FLU/ENU world -> MAVLink's FRD frames, covariances rotated alike).
recorder::Odometry ToOdometry(const vio::NavState& s, const LiveOptions& o, uint8_t reset_counter);

struct DepthJob {
  std::shared_ptr<const formats::FrameSet> frame;
  SE3 T_world_body;
  int64_t available_ns = 0;
};

// Depth and the map: the newest frame set VIO posed (a waiting one is replaced and counted as
// dropped), the disparity kernel, the world map (the same depth::WorldMap as omni depth:
// mapping.fusion, OctoMap), its snapshots every map_interval_s and the map files.
class DepthStage {
 public:
  static Result<std::unique_ptr<DepthStage>> Create(const Rig& rig, const LiveOptions& o, ResultsWriter* results, FailureLatch* failure);
  ~DepthStage();
  void Offer(DepthJob job);  // From the VIO thread.
  void Start();              // The depth thread (at a lower priority than VIO).
  Status RunWaiting();       // Lockstep: the waiting job on the caller's thread.
  void Finish();             // VIO is done: the last job, then the thread ends.
  struct Figures {
    uint64_t frames = 0, dropped = 0;
    LatencyStats latency;  // Window since the last call.
  };
  Figures TakeFigures();
  // At the end: the summary's depth and map figures, the map files written.
  Status Close(double wall_s, LiveSummary* sum);
  // Frames and drops so far (the capture's metadata before the recording closes).
  void Count(LiveSummary* sum);

 private:
  DepthStage(const LiveOptions& o, ResultsWriter* results, FailureLatch* failure) : o_(o), results_(results), failure_(failure) {}
  Status Step(const DepthJob& job);
  Status WriteSnapshot(int64_t t_ns);
  Status WriteMapFiles(const formats::PointCloud& cloud);
  void Run();

  const LiveOptions& o_;
  ResultsWriter* results_;
  FailureLatch* failure_;
  std::unique_ptr<depth::DepthEstimator> kernel_;
  std::unique_ptr<depth::WorldMap> world_;
  int64_t map_period_ns_ = 0, next_map_ns_ = 0;  // The depth thread's.
  std::thread thread_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::optional<DepthJob> slot_;
  bool done_ = false;
  uint64_t frames_ = 0, dropped_ = 0, map_updates_ = 0;
  Latencies latency_;
};

// VIO: every IMU sample and frame set in order (a bounded queue: only a VIO a whole queue behind
// has new items dropped, counted), the pose to ODOMETRY and the results, posed frame sets to depth.
// With capture, a frame set waits up to imu_wait_ms for the IMU to pass its stamp.
class VioStage {
 public:
  static Result<std::unique_ptr<VioStage>> Create(const Rig& rig, const LiveOptions& o, int64_t t_first, ResultsWriter* results, OdometrySink* odometry,
                                                  DepthStage* depth, WarningBoard* warnings, FailureLatch* failure);
  ~VioStage();
  // From the source: a frame set or IMU sample into the queue (or, in lockstep, through VIO and
  // depth before it returns). Errors: stopped, or a stage failed.
  Status Push(SourceItem it);
  void Start();
  // The source ended: the queue worked off, the frame sets still waiting for IMU flushed, the
  // thread joined. Idempotent.
  void Finish();
  // Lockstep: the frame sets still waiting for IMU, through VIO and depth.
  Status FlushLockstep();
  struct Figures {
    uint64_t frames = 0, dropped = 0;
    size_t queue = 0;
    LatencyStats latency, track, window;  // Windows since the last call.
  };
  Figures TakeFigures();
  // The summary's VIO figures; the pipeline flushed (its background window) first.
  Status Close(int64_t wall0, LiveSummary* sum);  // Also the summary's wall_s, after the flush.
  void Count(LiveSummary* sum);                   // What is counted so far (frame sets, VIO frames, gaps, latency).
  const std::vector<formats::StampedPose>& trajectory() const { return trajectory_; }

 private:
  VioStage(const LiveOptions& o, ResultsWriter* results, OdometrySink* odometry, DepthStage* depth, WarningBoard* warnings, FailureLatch* failure)
      : o_(o), results_(results), odometry_(odometry), depth_(depth), warnings_(warnings), failure_(failure) {}
  Status Step(const SourceItem& it);   // Through the IMU/frame order.
  Status Apply(const SourceItem& it);  // The pipeline's call for one item (as RunBatchVio).
  Status ApplyImu(const formats::ImuSample& s);
  Status ApplyFrame(const SourceItem& it);
  bool Next(SourceItem* it);  // The VIO thread's next item; false at the end or on failure.
  void Run();

  const LiveOptions& o_;
  ResultsWriter* results_;
  OdometrySink* odometry_;
  DepthStage* depth_;
  WarningBoard* warnings_;
  FailureLatch* failure_;
  std::unique_ptr<vio::VioPipeline> vio_;
  std::shared_ptr<const Rig> rig_;  // For the tracks' results, which may be written after the stage is gone.
  std::unique_ptr<vio::ImuFrameOrder<SourceItem>> order_;
  int64_t odometry_period_ns_ = 0;
  // The VIO thread's (or, in lockstep, the source's).
  int64_t last_imu_ns_ = -1, next_odometry_ns_ = 0;
  std::vector<formats::StampedPose> trajectory_;
  std::thread thread_;
  bool finished_ = false;
  // Under mu_: the queue and the figures the status thread reads.
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<SourceItem> queue_;
  size_t queued_frames_ = 0;
  bool source_done_ = false;
  uint64_t frame_sets_ = 0, frames_ = 0, estimated_ = 0, dropped_ = 0, imu_dropped_ = 0, frames_without_imu_ = 0, imu_gaps_ = 0;
  int64_t first_frame_ = -1, last_frame_ = -1;
  size_t queue_peak_ = 0;
  Latencies latency_, track_, window_;
};

// Status lines from their own thread (the source sleeps and the stages block), from the stages'
// figures. It also turns the caller's stop (and a failed stage) into the capture's stop.
class StatusReporter {
 public:
  StatusReporter(const LiveOptions& o, std::function<void(const LiveStatus&)> on_status, VioStage* vio, DepthStage* depth, OdometrySink* odometry,
                 WarningBoard* warnings, FailureLatch* failure)
      : o_(o), on_status_(std::move(on_status)), vio_(vio), depth_(depth), odometry_(odometry), warnings_(warnings), failure_(failure) {}
  ~StatusReporter() { Stop(); }
  void Start(int64_t wall0);
  void Stop();
  void SetCapture(const recorder::RecordStatus& st);  // The recorder's latest figures and warnings.
  const std::atomic<bool>* stop_capture() const { return &stop_capture_; }
  void StopCapture() { stop_capture_ = true; }

 private:
  void Run(int64_t wall0);
  LiveStatus Collect(int64_t now, double dt);

  const LiveOptions& o_;
  std::function<void(const LiveStatus&)> on_status_;
  VioStage* vio_;
  DepthStage* depth_;  // Null without depth.
  OdometrySink* odometry_;
  WarningBoard* warnings_;
  FailureLatch* failure_;
  std::thread thread_;
  std::atomic<bool> finished_{false}, stop_capture_{false};
  std::mutex mu_;
  std::string capture_line_;
  // The reporter thread's.
  uint64_t vio_last_ = 0, depth_last_ = 0, odometry_last_ = 0, dropped_reported_ = 0;
};

// A log played as if live. Paced: read (and its chunks decompressed) ahead on a thread of its own,
// each item released when the replay clock reaches its stamp. Lockstep: each item through every
// stage before the next is read.
class ReplaySource {
 public:
  ReplaySource(formats::LogReader* reader, const LiveOptions& o, int64_t t_first) : reader_(reader), o_(o), t_first_(t_first), data_now_(t_first) {}
  Status Run(int64_t wall0, const std::function<Status(SourceItem)>& push);
  // The data's clock for TIMESYNC: the replay clock, or in lockstep the newest stamp read.
  int64_t DataNow(int64_t wall0) const;

 private:
  Status RunLockstep(const std::function<Status(SourceItem)>& push);
  // Where the replay ends in log time: --duration S after the log's start (LiveOptions::duration_s), else the log's end.
  int64_t EndNs() const { return o_.duration_s > 0 ? t_first_ + static_cast<int64_t>(o_.duration_s * 1e9) : std::numeric_limits<int64_t>::max(); }
  Status RunPaced(int64_t wall0, const std::function<Status(SourceItem)>& push);
  int64_t Pace(int64_t wall0, int64_t t_ns) const;

  formats::LogReader* reader_;
  const LiveOptions& o_;
  int64_t t_first_;
  std::atomic<int64_t> data_now_;
};

}  // namespace omni::live::internal
