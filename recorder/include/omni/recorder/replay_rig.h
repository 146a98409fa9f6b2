#pragma once
// Fake cameras, their trigger and the IMU, from a log: bench set-ups and the recorder's and the
// live mode's end-to-end tests run the whole capture path without hardware. A timer fires trigger
// edges at rate_hz on the host clock; for edge k each camera serves the log's k-th frame set image
// stamped edge + latency + jitter (mid-exposure) and delivers it delivery_ms later; the IMU face
// serves the log's samples on the same timeline (log time + the offset of the pass's first edge),
// each when its time comes. Faults on request: a dropped frame (the sequence number advances,
// nothing comes), a late one (delivered late, stamp right), a camera stalling for a number of
// edges, a camera that stops, an IMU gap (samples lost). The log loops when it ends (the IMU
// timeline jumps back with it).
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "omni/recorder/sources.h"

namespace omni::recorder {

struct ReplayFault {
  enum class Kind { kDrop, kLate, kStall, kStop, kImuGap };
  Kind kind = Kind::kDrop;
  int camera = 0;      // Not for the IMU gap.
  int64_t edge = 0;    // The edge index (0 = the first); stop: from this edge on.
  double late_ms = 0;  // Late: extra delivery delay; IMU gap: its length, ms.
  int64_t count = 0;   // Stall: edges without frames (then the camera is back).
};
// "drop:CAM:EDGE", "late:CAM:EDGE:MS", "stall:CAM:EDGE:COUNT", "stop:CAM:EDGE", "imu-gap:EDGE:MS".
Result<ReplayFault> ParseReplayFault(const std::string& text);

// record.yaml's `replay` (the trigger's rate and the sets' latencies come from those sections).
struct ReplayRigOptions {
  std::string log;                  // Frames come from this log's frame sets, in order.
  double rate_hz = 20.0;            // Trigger rate.
  std::vector<double> latency_ms;   // Per camera: mid-exposure - edge (empty: 0).
  double jitter_ms = 0.5;           // Uniform +- on each frame's stamp.
  double delivery_ms = 8.0;         // Stamp -> the frame reaches the host (readout, USB).
  std::vector<std::string> faults;  // ParseReplayFault's spelling.
  uint64_t seed = 1;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("log", &log, "log whose frame sets the fake cameras serve (relative to the config file)");
    v.Field("jitter_ms", &jitter_ms, "uniform +- on each frame's stamp, ms");
    v.Field("delivery_ms", &delivery_ms, "stamp -> the frame reaches the host, ms");
    v.Field("faults", &faults, "drop:CAM:EDGE, late:CAM:EDGE:MS, stall:CAM:EDGE:COUNT, stop:CAM:EDGE, imu-gap:EDGE:MS");
    int64_t s = static_cast<int64_t>(seed);
    v.Field("seed", &s, "jitter seed");
    seed = static_cast<uint64_t>(s);
  }
  Status Validate() const;  // Faults parsed too.
};

class ReplayRig {
 public:
  static Result<std::unique_ptr<ReplayRig>> Open(const ReplayRigOptions& options);
  ~ReplayRig();
  int num_cameras() const { return num_cameras_; }
  // The two faces of the rig; each shares this object's timer (started by the first Start).
  std::unique_ptr<CameraSource> Cameras();
  std::unique_ptr<TriggerSource> Trigger();
  std::unique_ptr<ImuSource> Imu();
  uint64_t edges() const { return edges_fired_.load(); }

 private:
  class CameraFace;
  class TriggerFace;
  class ImuFace;
  explicit ReplayRig(const ReplayRigOptions& o) : o_(o) {}
  void StartOnce();
  void StopAll();
  void RunReader();
  // The timer thread: edges on the grid, each edge's images delivered after their latency, the
  // IMU samples at their time.
  struct TimerState;
  void RunTimer();
  void ServeDue(int64_t now, int64_t grid0, TimerState* st);                       // IMU samples and frames whose time has come.
  formats::FrameSet TakeSet(int64_t k);                                            // Edge k's set from the read-ahead (empty if the reader fell behind).
  void Expose(int64_t k, int64_t edge_ns, formats::FrameSet set, TimerState* st);  // The cameras' frames of edge k, to deliver.
  const ReplayFault* FaultAt(ReplayFault::Kind kind, int camera, int64_t k) const;
  bool InImuGap(int64_t grid_ns) const;
  // A face's Wait: up to timeout_ms for `queue` to fill (or the rig to fail), then all of it to *out.
  template <typename T>
  Status Drain(std::condition_variable& cv, std::deque<T>& queue, int timeout_ms, std::vector<T>* out);
  // The trigger grid's period (the scheduler's, in whole microseconds), ns: edges and the IMU
  // timeline both step by it.
  int64_t GridPeriodNs() const { return static_cast<int64_t>(std::llround(1e6 / o_.rate_hz)) * 1000; }
  ReplayRigOptions o_;
  std::vector<int64_t> latency_ns_;  // Per camera.
  std::vector<ReplayFault> faults_;
  int num_cameras_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> edges_fired_{0};
  bool started_ = false, reader_done_ = false;
  std::thread reader_, timer_;
  std::mutex mu_;
  std::condition_variable frames_cv_, edges_cv_, reader_cv_, imu_cv_;
  struct AheadSet {
    int64_t index = 0;  // The edge that serves it (sets are numbered over the passes).
    formats::FrameSet set;
  };
  std::deque<AheadSet> sets_;  // Read ahead from the log (bounded).
  std::deque<CameraFrame> delivered_;
  std::deque<TriggerEdge> edges_;
  std::deque<formats::ImuSample> imu_ahead_;  // Read with the sets, stamped on the edge grid (ns from its start).
  std::deque<formats::ImuSample> imu_out_;    // Served (host clock), waiting for the IMU face.
  bool serve_imu_ = false;                    // The IMU face was asked for.
  std::string error_;
  CameraSourceStats stats_;
};

}  // namespace omni::recorder
