#pragma once
// Frame-set assembly: each camera frame is matched to its trigger edge (after a per-camera
// latency correction: a frame's stamp is mid-exposure, the edge starts it), and the sets are
// emitted in trigger order. A set is complete (every camera once), incomplete (cameras missing:
// listed), or ambiguous (a camera matched twice, or a frame between two edges): flagged, never
// merged silently. Frames no edge explains are orphans, counted and dropped; sequence-number gaps
// per camera are counted as drops. Pure logic: the recorder feeds it from its capture threads.
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni::recorder {

// record.yaml's `sets` (num_cameras comes from the camera source).
struct AssemblerOptions {
  int num_cameras = 4;
  std::vector<double> latency_ms;  // Per camera: frame stamp - trigger edge (empty: 0).
  double match_window_ms = 5.0;    // |frame - (edge + latency)| allowed.
  double max_wait_ms = 100.0;      // A set waits this long (host time) for its cameras.
  template <typename V>
  void VisitFields(V& v) {
    v.Field("latency_ms", &latency_ms, "per camera: mid-exposure stamp - trigger edge, ms (empty: 0)");
    v.Field("match_window_ms", &match_window_ms, "a frame belongs to an edge within this, ms");
    v.Field("max_wait_ms", &max_wait_ms, "a set waits this long for its cameras, ms");
  }
  Status Validate() const;
  // In ns: the latencies (one per camera, 0 when none are given), the window and the wait.
  std::vector<int64_t> LatenciesNs() const;
  int64_t match_window_ns() const { return static_cast<int64_t>(match_window_ms * 1e6); }
  int64_t max_wait_ns() const { return static_cast<int64_t>(max_wait_ms * 1e6); }
};

// A captured frame; the image bytes stay with the caller (an id is enough here).
struct CapturedFrame {
  int camera = 0;
  int64_t stamp_ns = 0;   // Host clock, mid-exposure.
  uint32_t sequence = 0;  // The driver's frame counter.
  uint64_t handle = 0;    // The caller's reference to the image.
};

struct AssembledSet {
  enum class State { kComplete, kIncomplete, kAmbiguous };
  State state = State::kComplete;
  int64_t trigger_ns = 0;  // The set's stamp.
  uint32_t trigger_count = 0;
  std::vector<std::optional<CapturedFrame>> frames;  // Per camera.
  std::vector<int> ambiguous_cameras;                // Matched more than once (kAmbiguous).
  std::string problem;                               // Incomplete / ambiguous: what.
};

struct AssemblerStats {
  uint64_t sets = 0, complete = 0, incomplete = 0, ambiguous = 0;
  uint64_t orphan_frames = 0;     // No edge near them.
  std::vector<uint64_t> dropped;  // Per camera: sequence gaps.
  std::vector<uint64_t> frames;   // Per camera: frames seen.
  uint64_t missed_triggers = 0;   // Gaps in the edges' counts.
};

class FrameSetAssembler {
 public:
  static Result<std::unique_ptr<FrameSetAssembler>> Create(const AssemblerOptions& options);
  void AddTrigger(int64_t edge_ns, uint32_t count);
  void AddFrame(const CapturedFrame& frame);
  // Sets whose wait has ended at host time now_ns (or all, with flush), in trigger order.
  std::vector<AssembledSet> Poll(int64_t now_ns, bool flush = false);
  const AssemblerStats& stats() const { return stats_; }

 private:
  explicit FrameSetAssembler(const AssemblerOptions& o);
  struct Pending {
    int64_t edge_ns;
    uint32_t count;
    std::vector<std::vector<CapturedFrame>> frames;  // Per camera: every frame matched.
  };
  AssemblerOptions o_;
  std::vector<int64_t> latency_ns_;  // Per camera.
  int64_t match_window_ns_, max_wait_ns_;
  std::deque<Pending> pending_;      // By edge time.
  std::deque<CapturedFrame> early_;  // Frames that came before their edge.
  std::vector<std::optional<uint32_t>> last_seq_;
  std::vector<std::set<uint32_t>> missing_;  // Per camera: recent sequence gaps.
  std::optional<uint32_t> last_count_;
  AssemblerStats stats_;
  int64_t newest_edge_ = INT64_MIN;
  bool Match(const CapturedFrame& f);
};

}  // namespace omni::recorder
