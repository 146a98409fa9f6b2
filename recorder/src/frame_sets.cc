#include "omni/recorder/frame_sets.h"

#include <cstdlib>

namespace omni::recorder {

Status AssemblerOptions::Validate() const {
  if (num_cameras < 1) return InvalidArgumentError("sets: num_cameras must be >= 1");
  if (!latency_ms.empty() && static_cast<int>(latency_ms.size()) != num_cameras) {
    return InvalidArgumentError("sets.latency_ms: " + std::to_string(latency_ms.size()) + " values for " + std::to_string(num_cameras) + " cameras");
  }
  if (!(match_window_ms > 0) || !(max_wait_ms > match_window_ms)) return InvalidArgumentError("sets: need 0 < match_window_ms < max_wait_ms");
  return Status::Ok();
}

std::vector<int64_t> AssemblerOptions::LatenciesNs() const {
  std::vector<int64_t> ns(num_cameras, 0);
  for (size_t c = 0; c < latency_ms.size() && c < ns.size(); ++c) ns[c] = static_cast<int64_t>(latency_ms[c] * 1e6);
  return ns;
}

Result<std::unique_ptr<FrameSetAssembler>> FrameSetAssembler::Create(const AssemblerOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  return std::unique_ptr<FrameSetAssembler>(new FrameSetAssembler(o));
}

FrameSetAssembler::FrameSetAssembler(const AssemblerOptions& o)
    : o_(o), latency_ns_(o.LatenciesNs()), match_window_ns_(o.match_window_ns()), max_wait_ns_(o.max_wait_ns()) {
  last_seq_.resize(o_.num_cameras);
  missing_.resize(o_.num_cameras);
  stats_.dropped.assign(o_.num_cameras, 0);
  stats_.frames.assign(o_.num_cameras, 0);
}

void FrameSetAssembler::AddTrigger(int64_t edge_ns, uint32_t count) {
  if (last_count_) stats_.missed_triggers += static_cast<uint32_t>(count - *last_count_ - 1u);
  last_count_ = count;
  Pending p{edge_ns, count, std::vector<std::vector<CapturedFrame>>(o_.num_cameras)};
  pending_.push_back(std::move(p));
  if (edge_ns > newest_edge_) newest_edge_ = edge_ns;
  // Frames that arrived before this edge's message.
  std::deque<CapturedFrame> still;
  for (const CapturedFrame& f : early_) {
    if (!Match(f)) still.push_back(f);
  }
  early_.swap(still);
}

bool FrameSetAssembler::Match(const CapturedFrame& f) {
  Pending* best = nullptr;
  int64_t best_err = 0;
  int candidates = 0;
  for (Pending& p : pending_) {
    const int64_t err = std::llabs(f.stamp_ns - (p.edge_ns + latency_ns_[f.camera]));
    if (err > match_window_ns_) continue;
    ++candidates;
    if (!best || err < best_err) best = &p, best_err = err;
  }
  if (!best) return false;
  best->frames[f.camera].push_back(f);
  if (candidates > 1) best->frames[f.camera].push_back(f);  // Two edges fit: the set is ambiguous.
  return true;
}

void FrameSetAssembler::AddFrame(const CapturedFrame& f) {
  if (f.camera < 0 || f.camera >= o_.num_cameras) {
    ++stats_.orphan_frames;
    return;
  }
  ++stats_.frames[f.camera];
  // Sequence gaps are drops; a frame that fills a gap later (delivered out of order) is not.
  auto& last = last_seq_[f.camera];
  auto& gaps = missing_[f.camera];
  if (!last || f.sequence > *last) {
    for (uint32_t s = last ? *last + 1 : f.sequence; s < f.sequence; ++s) {
      ++stats_.dropped[f.camera];
      gaps.insert(s);
    }
    last = f.sequence;
    while (gaps.size() > 256) gaps.erase(gaps.begin());  // Only recent gaps can still be filled.
  } else if (gaps.erase(f.sequence)) {
    --stats_.dropped[f.camera];
  }
  if (Match(f)) return;
  // Its edge may not have arrived yet (the trigger line and the cameras are separate paths).
  if (f.stamp_ns > newest_edge_ + latency_ns_[f.camera] + match_window_ns_ || pending_.empty()) {
    early_.push_back(f);
  } else {
    ++stats_.orphan_frames;
  }
}

std::vector<AssembledSet> FrameSetAssembler::Poll(int64_t now_ns, bool flush) {
  std::vector<AssembledSet> out;
  while (!pending_.empty()) {
    Pending& p = pending_.front();
    bool full = true;
    for (const auto& c : p.frames) full = full && c.size() == 1;
    if (!flush && !full && now_ns < p.edge_ns + max_wait_ns_) break;
    AssembledSet s;
    s.trigger_ns = p.edge_ns;
    s.trigger_count = p.count;
    s.frames.resize(o_.num_cameras);
    std::string missing, doubled;
    for (int c = 0; c < o_.num_cameras; ++c) {
      if (p.frames[c].empty())
        missing += (missing.empty() ? "" : ",") + std::to_string(c);
      else
        s.frames[c] = p.frames[c].front();
      if (p.frames[c].size() > 1) {
        doubled += (doubled.empty() ? "" : ",") + std::to_string(c);
        s.ambiguous_cameras.push_back(c);
      }
    }
    if (!doubled.empty()) {
      s.state = AssembledSet::State::kAmbiguous;
      s.problem = "cameras " + doubled + " matched more than once";
      ++stats_.ambiguous;
    } else if (!missing.empty()) {
      s.state = AssembledSet::State::kIncomplete;
      s.problem = "cameras " + missing + " missing";
      ++stats_.incomplete;
    } else {
      ++stats_.complete;
    }
    ++stats_.sets;
    out.push_back(std::move(s));
    pending_.pop_front();
  }
  // Early frames that no edge claimed in time are orphans.
  while (!early_.empty() && (flush || early_.front().stamp_ns + max_wait_ns_ < now_ns)) {
    ++stats_.orphan_frames;
    early_.pop_front();
  }
  return out;
}

}  // namespace omni::recorder
