// Frame-set assembly over 10 s of a simulated 20 Hz, four-camera capture with jitter, frames that
// arrive before their edge's message, a dropped frame, a late frame (within and beyond the wait),
// a duplicate, a stray frame and a lost trigger message: every set and every frame accounted for.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "omni/recorder/frame_sets.h"

namespace omni::recorder {
namespace {

TEST(FrameSets, EveryFrameAndEverySetIsAccountedFor) {
  AssemblerOptions o;
  o.num_cameras = 4;
  o.latency_ms = {3.0, 3.1, 3.2, 3.3};  // Mid-exposure after the edge.
  const std::vector<int64_t> latency_ns = o.LatenciesNs();
  auto a = FrameSetAssembler::Create(o);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  struct Event {
    int64_t arrival;
    bool trigger;
    int64_t edge;
    uint32_t count;
    CapturedFrame frame;
  };
  std::vector<Event> ev;
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> jitter_us(-1000, 1000), delay_us(1000, 8000);
  const int64_t period = 50'000'000, t0 = 1'000'000'000;
  for (uint32_t k = 0; k < 200; ++k) {
    const int64_t edge = t0 + k * period;
    if (k != 170) ev.push_back({edge + 2'000'000, true, edge, k, {}});  // The trigger message comes over serial, 2 ms later.
    for (int c = 0; c < 4; ++c) {
      if (k == 50 && c == 1) continue;  // Dropped by the driver: a sequence gap.
      CapturedFrame f{c, edge + latency_ns[c] + jitter_us(rng) * 1000, k, 1000u * k + c};
      int64_t arrival = f.stamp_ns + delay_us(rng) * 1000;
      if (k == 80 && c == 2) arrival += 60'000'000;    // Late, within the 100 ms wait.
      if (k == 120 && c == 3) arrival += 200'000'000;  // Too late.
      ev.push_back({arrival, false, 0, 0, f});
      if (k == 30 && c == 2) {  // The same camera twice for one edge.
        CapturedFrame d = f;
        d.stamp_ns += 500'000, d.sequence = k, d.handle = 999999;
        ev.push_back({arrival + 1'000'000, false, 0, 0, d});
      }
    }
    if (k == 150) ev.push_back({edge + 30'000'000, false, 0, 0, {0, edge + 25'000'000, 150, 777777}});  // Between edges.
  }
  std::stable_sort(ev.begin(), ev.end(), [](const Event& x, const Event& y) { return x.arrival < y.arrival; });
  std::vector<AssembledSet> sets;
  for (const Event& e : ev) {
    if (e.trigger) {
      (*a)->AddTrigger(e.edge, e.count);
    } else {
      (*a)->AddFrame(e.frame);
    }
    for (auto& s : (*a)->Poll(e.arrival)) sets.push_back(std::move(s));
  }
  for (auto& s : (*a)->Poll(0, true)) sets.push_back(std::move(s));
  const AssemblerStats& st = (*a)->stats();
  ASSERT_EQ(sets.size(), 199u);  // 200 edges, one message lost.
  EXPECT_EQ(st.missed_triggers, 1u);
  for (size_t i = 1; i < sets.size(); ++i) EXPECT_GT(sets[i].trigger_ns, sets[i - 1].trigger_ns);  // In trigger order.
  std::map<uint32_t, const AssembledSet*> by;
  for (const auto& s : sets) by[s.trigger_count] = &s;
  EXPECT_EQ(by[50]->state, AssembledSet::State::kIncomplete);
  EXPECT_EQ(by[50]->problem, "cameras 1 missing");
  EXPECT_EQ(by[120]->state, AssembledSet::State::kIncomplete);
  EXPECT_EQ(by[120]->problem, "cameras 3 missing");
  EXPECT_EQ(by[30]->state, AssembledSet::State::kAmbiguous);
  EXPECT_EQ(by[80]->state, AssembledSet::State::kComplete);  // The late frame made it.
  EXPECT_EQ(st.complete, 196u);
  EXPECT_EQ(st.incomplete, 2u);
  EXPECT_EQ(st.ambiguous, 1u);
  // Orphans: the frame too late for set 120, the stray one, the four frames of the lost edge 170.
  EXPECT_EQ(st.orphan_frames, 6u);
  EXPECT_EQ(st.dropped[1], 1u);
  EXPECT_EQ(st.dropped[0] + st.dropped[2] + st.dropped[3], 0u);
  // Complete sets hold the right frames.
  for (const auto& s : sets) {
    if (s.state != AssembledSet::State::kComplete) continue;
    for (int c = 0; c < 4; ++c) {
      ASSERT_TRUE(s.frames[c].has_value());
      EXPECT_EQ(s.frames[c]->handle, 1000u * s.trigger_count + c);
    }
  }
  // Every frame seen is in a set, or counted (orphan, or the duplicate in the ambiguous set).
  uint64_t in_sets = 0, seen = 0;
  for (const auto& s : sets) {
    for (const auto& f : s.frames) in_sets += f.has_value();
  }
  for (uint64_t n : st.frames) seen += n;
  EXPECT_EQ(seen, in_sets + st.orphan_frames + 1);  // + the duplicate.
}

TEST(FrameSets, BadOptions) {
  AssemblerOptions o;
  o.latency_ms = {1, 2};
  const auto two = FrameSetAssembler::Create(o);
  ASSERT_FALSE(two.ok());
  EXPECT_NE(two.status().message().find("sets.latency_ms: 2 values for 4 cameras"), std::string::npos) << two.status().ToString();
  o.latency_ms.clear();
  o.match_window_ms = 0;
  EXPECT_FALSE(FrameSetAssembler::Create(o).ok());
  o.match_window_ms = 200;  // Longer than the wait: a set would close before its frames could match.
  EXPECT_FALSE(FrameSetAssembler::Create(o).ok());
  o.match_window_ms = 5;
  EXPECT_TRUE(FrameSetAssembler::Create(o).ok());
}

}  // namespace
}  // namespace omni::recorder
