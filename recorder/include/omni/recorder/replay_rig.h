#pragma once
// Fake cameras and their trigger, from a log: bench set-ups and the recorder's end-to-end tests
// run the whole capture path without hardware. A timer fires trigger edges at rate_hz on the host
// clock; for every edge each camera serves the log's next frame set image stamped edge + latency
// + jitter (mid-exposure) and delivers it delivery_ms later, with the faults asked for: a dropped
// frame (the sequence number advances, nothing comes), a late one (delivered late, stamp right),
// a camera that stops. The log loops when it ends.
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
  enum class Kind { kDrop, kLate, kStop };
  Kind kind = Kind::kDrop;
  int camera = 0;
  int64_t edge = 0;      // Drop / late: the edge index (0 = the first); stop: from this edge on.
  double late_ms = 0;    // Late: extra delivery delay.
};
// "drop:CAM:EDGE", "late:CAM:EDGE:MS", "stop:CAM:EDGE".
Result<ReplayFault> ParseReplayFault(const std::string& text);

struct ReplayRigOptions {
  std::string log;                 // Frames come from this log's frame sets, in order.
  double rate_hz = 20.0;           // Trigger rate.
  std::vector<int64_t> latency_ns; // Per camera: mid-exposure - edge (empty: 0).
  double jitter_ms = 0.5;          // Uniform +- on each frame's stamp.
  double delivery_ms = 8.0;        // Stamp -> the frame reaches the host (readout, USB).
  std::vector<ReplayFault> faults;
  uint64_t seed = 1;
  Status Validate() const;
};

class ReplayRig {
 public:
  static Result<std::unique_ptr<ReplayRig>> Open(const ReplayRigOptions& options);
  ~ReplayRig();
  int num_cameras() const { return num_cameras_; }
  // The two faces of the rig; each shares this object's timer (started by the first Start).
  std::unique_ptr<CameraSource> Cameras();
  std::unique_ptr<TriggerSource> Trigger();
  uint64_t edges() const { return edges_fired_.load(); }

 private:
  class CameraFace;
  class TriggerFace;
  explicit ReplayRig(const ReplayRigOptions& o) : o_(o) {}
  void StartOnce();
  void StopAll();
  void RunReader();
  void RunTimer();
  ReplayRigOptions o_;
  int num_cameras_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> edges_fired_{0};
  bool started_ = false, reader_done_ = false;
  std::thread reader_, timer_;
  std::mutex mu_;
  std::condition_variable frames_cv_, edges_cv_, reader_cv_;
  std::deque<formats::FrameSet> sets_;      // Read ahead from the log (bounded).
  std::deque<CameraFrame> delivered_;
  std::deque<TriggerEdge> edges_;
  std::string error_;
  CameraSourceStats stats_;
};

}  // namespace omni::recorder
