#include "omni/recorder/replay_rig.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <sstream>

#include <fmt/format.h>

namespace omni::recorder {
namespace {

constexpr size_t kReadAhead = 20;  // Frame sets read ahead of the timer (1 s at 20 Hz).

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(item);
  return out;
}

bool ParseNumber(const std::string& s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0' && std::isfinite(*v);
}

}  // namespace

Result<ReplayFault> ParseReplayFault(const std::string& text) {
  const std::vector<std::string> p = Split(text, ':');
  ReplayFault f;
  const auto bad = [&](const std::string& why) {
    return InvalidArgumentError("replay fault '" + text + "': " + why +
                                " (drop:CAM:EDGE, late:CAM:EDGE:MS, stall:CAM:EDGE:COUNT, stop:CAM:EDGE or imu-gap:EDGE:MS)");
  };
  if (p.empty()) return bad("empty");
  using K = ReplayFault::Kind;
  if (p[0] == "drop")
    f.kind = K::kDrop;
  else if (p[0] == "late")
    f.kind = K::kLate;
  else if (p[0] == "stall")
    f.kind = K::kStall;
  else if (p[0] == "stop")
    f.kind = K::kStop;
  else if (p[0] == "imu-gap")
    f.kind = K::kImuGap;
  else
    return bad("unknown kind '" + p[0] + "'");
  const size_t fields = f.kind == K::kLate || f.kind == K::kStall ? 4u : 3u;
  if (p.size() != fields) return bad("wrong number of fields");
  const auto whole = [](const std::string& t, double* v) { return ParseNumber(t, v) && *v >= 0 && *v == std::floor(*v); };
  double cam = 0, edge = 0, x = 0;
  if (f.kind == K::kImuGap) {
    if (!whole(p[1], &edge)) return bad("edge '" + p[1] + "'");
    if (!ParseNumber(p[2], &x) || x <= 0) return bad("length '" + p[2] + "' ms");
    f.edge = static_cast<int64_t>(edge);
    f.late_ms = x;
    return f;
  }
  if (!whole(p[1], &cam)) return bad("camera '" + p[1] + "'");
  if (!whole(p[2], &edge)) return bad("edge '" + p[2] + "'");
  if (f.kind == K::kLate && (!ParseNumber(p[3], &x) || x <= 0)) return bad("delay '" + p[3] + "' ms");
  if (f.kind == K::kStall && (!whole(p[3], &x) || x < 1)) return bad("count '" + p[3] + "' edges");
  f.camera = static_cast<int>(cam);
  f.edge = static_cast<int64_t>(edge);
  if (f.kind == K::kLate) f.late_ms = x;
  if (f.kind == K::kStall) f.count = static_cast<int64_t>(x);
  return f;
}

Status ReplayRigOptions::Validate() const {
  if (log.empty()) return InvalidArgumentError("replay: no log given");
  if (rate_hz <= 0 || rate_hz > 1000) return InvalidArgumentError(fmt::format("replay: rate_hz {} (0 to 1000)", rate_hz));
  if (jitter_ms < 0 || delivery_ms < 0) return InvalidArgumentError("replay: jitter_ms and delivery_ms must be >= 0");
  for (const std::string& f : faults) OMNI_RETURN_IF_ERROR(ParseReplayFault(f).status());
  return Status::Ok();
}

class ReplayRig::CameraFace : public CameraSource {
 public:
  explicit CameraFace(ReplayRig* rig) : rig_(rig) {}
  int num_cameras() const override { return rig_->num_cameras_; }
  Status Start() override {
    rig_->StartOnce();
    return Status::Ok();
  }
  Status Wait(int timeout_ms, std::vector<CameraFrame>* out) override {
    std::unique_lock<std::mutex> l(rig_->mu_);
    rig_->frames_cv_.wait_for(l, std::chrono::milliseconds(timeout_ms), [&] { return !rig_->delivered_.empty() || !rig_->error_.empty(); });
    if (!rig_->error_.empty()) return IoError(rig_->error_);
    for (CameraFrame& f : rig_->delivered_) {
      ++rig_->stats_.frames[f.camera];
      out->push_back(std::move(f));
    }
    rig_->delivered_.clear();
    return Status::Ok();
  }
  void Stop() override { rig_->StopAll(); }
  CameraSourceStats stats() const override {
    std::lock_guard<std::mutex> l(rig_->mu_);
    return rig_->stats_;
  }
  std::vector<std::string> Describe() const override {
    std::vector<std::string> d;
    for (int c = 0; c < rig_->num_cameras_; ++c) d.push_back(fmt::format("replay of {} camera {}", rig_->o_.log, c));
    return d;
  }

 private:
  ReplayRig* rig_;
};

class ReplayRig::TriggerFace : public TriggerSource {
 public:
  explicit TriggerFace(ReplayRig* rig) : rig_(rig) {}
  Status Start() override {
    rig_->StartOnce();
    return Status::Ok();
  }
  Status Wait(int timeout_ms, std::vector<TriggerEdge>* out) override { return rig_->Drain(rig_->edges_cv_, rig_->edges_, timeout_ms, out); }
  void Stop() override { rig_->StopAll(); }
  std::string Describe() const override { return fmt::format("replay timer, {} Hz", rig_->o_.rate_hz); }

 private:
  ReplayRig* rig_;
};

class ReplayRig::ImuFace : public ImuSource {
 public:
  explicit ImuFace(ReplayRig* rig) : rig_(rig) {}
  Status Start() override {
    rig_->StartOnce();
    return Status::Ok();
  }
  Status Wait(int timeout_ms, std::vector<formats::ImuSample>* out) override { return rig_->Drain(rig_->imu_cv_, rig_->imu_out_, timeout_ms, out); }
  void Stop() override { rig_->StopAll(); }
  std::string Describe() const override { return fmt::format("replay of {} IMU", rig_->o_.log); }

 private:
  ReplayRig* rig_;
};

template <typename T>
Status ReplayRig::Drain(std::condition_variable& cv, std::deque<T>& queue, int timeout_ms, std::vector<T>* out) {
  std::unique_lock<std::mutex> l(mu_);
  cv.wait_for(l, std::chrono::milliseconds(timeout_ms), [&] { return !queue.empty() || !error_.empty(); });
  if (!error_.empty()) return IoError(error_);
  out->insert(out->end(), queue.begin(), queue.end());
  queue.clear();
  return Status::Ok();
}

Result<std::unique_ptr<ReplayRig>> ReplayRig::Open(const ReplayRigOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(o.log));
  std::unique_ptr<ReplayRig> rig(new ReplayRig(o));
  rig->num_cameras_ = reader->num_cameras();
  if (rig->num_cameras_ < 1) return InvalidArgumentError(o.log + ": no cameras in the log's rig");
  if (!o.latency_ms.empty() && static_cast<int>(o.latency_ms.size()) != rig->num_cameras_) {
    return InvalidArgumentError(fmt::format("replay: {} latencies for {} cameras", o.latency_ms.size(), rig->num_cameras_));
  }
  rig->latency_ns_.assign(rig->num_cameras_, 0);
  for (size_t c = 0; c < o.latency_ms.size(); ++c) rig->latency_ns_[c] = static_cast<int64_t>(o.latency_ms[c] * 1e6);
  for (const std::string& text : o.faults) {
    const ReplayFault f = *ParseReplayFault(text);  // Validate parsed them.
    if (f.camera >= rig->num_cameras_) return InvalidArgumentError(fmt::format("replay fault: camera {} (the log has {})", f.camera, rig->num_cameras_));
    rig->faults_.push_back(f);
  }
  rig->stats_.frames.assign(rig->num_cameras_, 0);
  rig->stats_.error_frames.assign(rig->num_cameras_, 0);
  return rig;
}

ReplayRig::~ReplayRig() { StopAll(); }

std::unique_ptr<CameraSource> ReplayRig::Cameras() { return std::make_unique<CameraFace>(this); }
std::unique_ptr<TriggerSource> ReplayRig::Trigger() { return std::make_unique<TriggerFace>(this); }
std::unique_ptr<ImuSource> ReplayRig::Imu() {
  std::lock_guard<std::mutex> l(mu_);
  serve_imu_ = true;
  return std::make_unique<ImuFace>(this);
}

void ReplayRig::StartOnce() {
  std::lock_guard<std::mutex> l(mu_);
  if (started_) return;
  started_ = true;
  reader_ = std::thread([this] { RunReader(); });
  timer_ = std::thread([this] { RunTimer(); });
}

void ReplayRig::StopAll() {
  stop_ = true;
  reader_cv_.notify_all();
  frames_cv_.notify_all();
  edges_cv_.notify_all();
  imu_cv_.notify_all();
  if (reader_.joinable()) reader_.join();
  if (timer_.joinable()) timer_.join();
}

void ReplayRig::RunReader() {
  const int64_t period_ns = GridPeriodNs();
  int64_t index = 0;  // Of the next set, over the passes.
  bool first_pass = true;
  while (!stop_) {
    uint64_t sets = 0;
    Result<std::unique_ptr<formats::LogReader>> reader = formats::LogReader::Open(o_.log);
    Status s = reader.status();
    if (s.ok()) {
      // The IMU on the edge grid: a sample at log time t of a pass whose first set is served by
      // edge k0 (log time t0) is due k0 * period + (t - t0) after the grid's start. Samples before
      // the pass's first set wait for it (the first pass keeps them, due before the first edge).
      int64_t pass_k0 = index, pass_t0 = -1;
      std::vector<formats::ImuSample> early;
      const auto serve = [&](formats::ImuSample m) {  // Under mu_.
        m.t_ns = pass_k0 * period_ns + (m.t_ns - pass_t0);
        imu_ahead_.push_back(m);
      };
      bool imu = false;
      {
        std::lock_guard<std::mutex> l(mu_);
        imu = serve_imu_;
      }
      formats::LogReader::Callbacks cb;
      if (imu) {
        cb.on_imu = [&](const formats::ImuSample& m) -> Status {
          if (pass_t0 < 0) {
            if (first_pass) early.push_back(m);
            return Status::Ok();
          }
          std::lock_guard<std::mutex> l(mu_);
          serve(m);
          return Status::Ok();
        };
      }
      cb.on_frame_set = [&](const formats::FrameSet& set) -> Status {
        std::unique_lock<std::mutex> l(mu_);
        reader_cv_.wait(l, [&] { return stop_ || sets_.size() < kReadAhead; });
        if (stop_) return CancelledError("stopped");
        if (pass_t0 < 0) {
          pass_t0 = set.t_ns;
          for (const formats::ImuSample& m : early) serve(m);
          early.clear();
        }
        sets_.push_back({index++, set});
        ++sets;
        frames_cv_.notify_all();
        return Status::Ok();
      };
      s = (*reader)->Read(cb);
      first_pass = false;
    }
    if (stop_) return;
    {
      std::lock_guard<std::mutex> l(mu_);
      reader_done_ = true;  // One pass done (a log shorter than the read-ahead starts the timer).
      frames_cv_.notify_all();
    }
    if (!s.ok() || sets == 0) {
      std::lock_guard<std::mutex> l(mu_);
      error_ = s.ok() ? o_.log + ": no frame sets to replay" : "replay: " + s.message();
      frames_cv_.notify_all();
      edges_cv_.notify_all();
      return;
    }
  }
}

struct ReplayRig::TimerState {
  struct Delivery {
    int64_t at;
    CameraFrame frame;
    bool operator>(const Delivery& o) const { return at > o.at; }
  };
  explicit TimerState(const ReplayRigOptions& o, int cameras) : rng(o.seed), jitter(-o.jitter_ms, o.jitter_ms), sequence(cameras, 0) {}
  std::mt19937_64 rng;
  std::uniform_real_distribution<double> jitter;
  std::vector<uint32_t> sequence;  // Per camera: frames exposed (drops included).
  std::priority_queue<Delivery, std::vector<Delivery>, std::greater<>> pending;
};

const ReplayFault* ReplayRig::FaultAt(ReplayFault::Kind kind, int cam, int64_t k) const {
  using K = ReplayFault::Kind;
  for (const ReplayFault& f : faults_) {
    if (f.kind != kind || f.camera != cam) continue;
    const bool hit = kind == K::kStop ? k >= f.edge : kind == K::kStall ? k >= f.edge && k < f.edge + f.count : k == f.edge;
    if (hit) return &f;
  }
  return nullptr;
}

bool ReplayRig::InImuGap(int64_t grid_ns) const {
  for (const ReplayFault& f : faults_) {
    if (f.kind != ReplayFault::Kind::kImuGap) continue;
    const int64_t from = f.edge * GridPeriodNs();
    if (grid_ns >= from && grid_ns < from + static_cast<int64_t>(f.late_ms * 1e6)) return true;
  }
  return false;
}

void ReplayRig::RunTimer() {
  // The edges come from the firmware's scheduler on the host clock: a timer woken too late
  // skips the pulse (as the real trigger does) instead of crowding the next one.
  {
    // The first pulse only once the read-ahead is full: opening the log must not cost frames.
    std::unique_lock<std::mutex> l(mu_);
    frames_cv_.wait_for(l, std::chrono::seconds(10), [&] { return stop_ || sets_.size() >= kReadAhead || !error_.empty() || reader_done_; });
  }
  const uint64_t period_us = static_cast<uint64_t>(GridPeriodNs() / 1000);
  omk_trigger_scheduler sched{};
  omk_trigger_init(&sched, static_cast<uint64_t>((HostNowNs() + 100'000'000) / 1000), period_us, std::min<uint64_t>(1000, period_us / 2));
  sched.max_late_us = period_us / 4;
  TimerState st(o_, num_cameras_);
  const int64_t grid0 = static_cast<int64_t>(sched.start_us) * 1000;  // The first edge; the IMU's timeline starts here.
  while (!stop_) {
    const int64_t due = static_cast<int64_t>(sched.start_us + static_cast<uint64_t>(sched.next_k) * sched.period_us) * 1000;
    int64_t wake = st.pending.empty() ? due : std::min(due, st.pending.top().at);
    {
      std::lock_guard<std::mutex> l(mu_);
      if (!imu_ahead_.empty()) wake = std::min(wake, grid0 + imu_ahead_.front().t_ns);
    }
    const int64_t now = HostNowNs();
    if (now < wake) {
      SleepUntilNs(std::min(wake, now + 50'000'000));
      continue;
    }
    ServeDue(now, grid0, &st);
    if (now < due) continue;
    omk_trigger pulse{};
    if (!omk_trigger_poll(&sched, static_cast<uint64_t>(now / 1000), &pulse)) continue;  // Too late: skipped.
    const int64_t k = pulse.count;
    formats::FrameSet set = TakeSet(k);
    // Stamped on the grid (the exposure starts with the edge; the timer's wake-up jitter is not the camera's).
    const int64_t edge_ns = grid0 + k * GridPeriodNs();
    {
      std::lock_guard<std::mutex> l(mu_);
      edges_.push_back({edge_ns, pulse.count});
      edges_cv_.notify_all();
    }
    ++edges_fired_;
    Expose(k, edge_ns, std::move(set), &st);
  }
}

void ReplayRig::ServeDue(int64_t now, int64_t grid0, TimerState* st) {
  {
    std::lock_guard<std::mutex> l(mu_);
    bool any = false;
    while (!imu_ahead_.empty() && grid0 + imu_ahead_.front().t_ns <= now) {
      formats::ImuSample m = imu_ahead_.front();
      imu_ahead_.pop_front();
      if (InImuGap(m.t_ns)) continue;  // Lost on the link.
      m.t_ns += grid0;
      imu_out_.push_back(m);
      any = true;
    }
    if (any) imu_cv_.notify_all();
  }
  std::vector<CameraFrame> ready;
  while (!st->pending.empty() && st->pending.top().at <= now) {
    ready.push_back(std::move(const_cast<TimerState::Delivery&>(st->pending.top()).frame));
    st->pending.pop();
  }
  if (!ready.empty()) {
    std::lock_guard<std::mutex> l(mu_);
    for (CameraFrame& f : ready) delivered_.push_back(std::move(f));
    frames_cv_.notify_all();
  }
}

// The sets of skipped edges are passed over, so images and IMU stay on one timeline.
formats::FrameSet ReplayRig::TakeSet(int64_t k) {
  formats::FrameSet set;
  std::unique_lock<std::mutex> l(mu_);
  for (;;) {
    frames_cv_.wait_for(l, std::chrono::milliseconds(20), [&] { return stop_ || !sets_.empty() || !error_.empty(); });
    if (sets_.empty() || sets_.front().index > k) break;  // Else the reader fell behind: the edge fires, the cameras have nothing.
    const bool mine = sets_.front().index == k;
    if (mine) set = std::move(sets_.front().set);
    sets_.pop_front();
    reader_cv_.notify_all();
    if (mine) break;
  }
  return set;
}

void ReplayRig::Expose(int64_t k, int64_t edge_ns, formats::FrameSet set, TimerState* st) {
  using K = ReplayFault::Kind;
  for (int c = 0; c < num_cameras_; ++c) {
    if (c >= static_cast<int>(set.images.size()) || !set.images[c] || FaultAt(K::kStop, c, k)) continue;
    const uint32_t seq = st->sequence[c]++;
    if (FaultAt(K::kDrop, c, k) || FaultAt(K::kStall, c, k)) continue;  // Exposed, lost on the way: a sequence gap.
    CameraFrame f;
    f.camera = c;
    f.sequence = seq;
    f.stamp_ns = edge_ns + latency_ns_[c] + static_cast<int64_t>(st->jitter(st->rng) * 1e6);
    f.image = std::move(*set.images[c]);
    const ReplayFault* late = FaultAt(K::kLate, c, k);
    const int64_t at = f.stamp_ns + static_cast<int64_t>((o_.delivery_ms + (late ? late->late_ms : 0)) * 1e6);
    st->pending.push({at, std::move(f)});
  }
}

}  // namespace omni::recorder
