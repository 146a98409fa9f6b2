#include "omni/viewer/log_player.h"

#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "omni/core/logging.h"
#include "omni/formats/log.h"
#include "omni/formats/scene_messages.h"

namespace omni::viewer {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kRate = "playback.rate";
constexpr const char* kPaused = "playback.paused";
constexpr const char* kSeek = "playback.seek_s";
constexpr const char* kPosition = "playback.position_s";

// A stop of a pass that is not an error.
constexpr const char* kSeekRequested = "seek requested";

Parameter Number(const std::string& name, double v) {
  Parameter p;
  p.name = name;
  p.number = v;
  return p;
}

// The controls, set from the server thread, read by the playback loop.
struct Controls {
  std::mutex mu;
  double rate = 1;
  bool paused = false;
  std::optional<double> seek_s;
  bool changed = false;  // Rate or pause: re-anchor the clock.

  std::optional<double> TakeSeek() {
    std::lock_guard<std::mutex> l(mu);
    std::optional<double> s = seek_s;
    seek_s.reset();
    return s;
  }
  bool SeekPending() {
    std::lock_guard<std::mutex> l(mu);
    return seek_s.has_value();
  }
  Status Set(const Parameter& p, double duration_s) {
    std::lock_guard<std::mutex> l(mu);
    if (p.name == kRate) {
      if (!(p.number > 0 && p.number <= 100)) return InvalidArgumentError(fmt::format("{} must be in (0, 100]", p.number));
      rate = p.number;
    } else if (p.name == kPaused) {
      paused = p.boolean;
    } else if (p.name == kSeek) {
      if (!(p.number >= 0 && p.number <= duration_s)) return InvalidArgumentError(fmt::format("{} s is outside the log (0 .. {:.3f} s)", p.number, duration_s));
      seek_s = p.number;
    }
    changed = true;
    return Status::Ok();
  }
};

// One log served: the server with the log's channels, and passes through the log in time order.
class Player {
 public:
  Player(const formats::LogReader& reader, const PlayOptions& o, double duration_s, int64_t first_ns)
      : reader_(reader), o_(o), duration_s_(duration_s), first_ns_(first_ns) {
    controls_.rate = o.rate;
  }

  // The declared parameters (only the controls writable) and the server, the log's channels on it.
  Status Start(const std::string& path, ServerOptions so) {
    Parameter paused;
    paused.name = kPaused;
    paused.type = Parameter::Type::kBool;
    Parameter log_name;
    log_name.name = "log";
    log_name.type = Parameter::Type::kString;
    log_name.string = path;
    so.parameters = {
        Number(kRate, o_.rate), paused, Number(kSeek, o_.start_s), Number(kPosition, o_.start_s), Number("playback.duration_s", duration_s_), log_name};
    so.writable = {kRate, kPaused, kSeek};
    so.time = true;
    so.on_set_parameter = [this](const Parameter& p) { return controls_.Set(p, duration_s_); };
    OMNI_ASSIGN_OR_RETURN(server_, FoxgloveServer::Start(so));
    const auto& schemas = reader_.mcap().schemas();
    for (const auto& [id, ch] : reader_.mcap().channels()) {
      const auto s = schemas.find(ch.schema_id);
      const bool has = s != schemas.end();
      channel_of_[id] = server_->AddChannel(ch.topic, has ? s->second.name : "", has ? s->second.data : "", ch.message_encoding, has ? s->second.encoding : "",
                                            ch.topic == formats::kTfStaticTopic);
    }
    return Status::Ok();
  }

  bool Stopped() const { return o_.interrupted && o_.interrupted(); }

  // Until the first subscription (and the ones a client sends right after it); false: interrupted.
  bool WaitForSubscriber() {
    while (server_->stats().subscriptions == 0) {
      if (Stopped()) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    return true;
  }

  // One pass from `from_s`: ok at the end of the log, kCancelled on a seek (kSeekRequested) or an
  // interrupt.
  Status Pass(double from_s) {
    wall0_ = Clock::now();
    position_ns_ = log0_ = first_ns_ + static_cast<int64_t>(from_s * 1e9);
    {
      std::lock_guard<std::mutex> l(controls_.mu);
      rate_ = controls_.rate;
      controls_.changed = false;
    }
    next_time_ = wall0_;
    formats::McapIndexedReader::MessageFilter filter;
    filter.start_time = static_cast<uint64_t>(log0_);
    return reader_.mcap().ReadMessages(filter, [this](const formats::mcap::Channel& ch, const formats::mcap::Message& m) -> Status {
      const int64_t t = static_cast<int64_t>(m.log_time);
      OMNI_RETURN_IF_ERROR(WaitUntil(t));
      position_ns_ = t;
      server_->Publish(channel_of_[ch.id], t, m.data);
      ++sum_.messages;
      if (Clock::now() >= next_time_) {  // The client's timeline at 20 Hz; the position now and then.
        server_->PublishTime(t);
        next_time_ = Clock::now() + std::chrono::milliseconds(50);
        const double pos = static_cast<double>(t - first_ns_) * 1e-9;
        if (sum_.messages % 10 == 0) server_->UpdateParameter(Number(kPosition, pos));
        if (o_.progress) o_.progress(pos, duration_s_);
      }
      return Status::Ok();
    });
  }

  // The end of a pass: where to go on from (nullopt: stop).
  std::optional<double> AtEnd(int64_t last_ns) {
    ++sum_.passes;
    server_->PublishTime(last_ns);
    server_->UpdateParameter(Number(kPosition, duration_s_));
    if (o_.loop) return 0.0;
    if (o_.exit_at_end) return std::nullopt;
    while (!Stopped() && !controls_.SeekPending()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (Stopped()) return std::nullopt;
    return Seek();
  }

  // A seek: what was queued for the old position is dropped.
  std::optional<double> Seek() {
    std::optional<double> s = controls_.TakeSeek();
    if (s) server_->ClearQueue();
    return s;
  }

  PlaySummary Finish() {
    // What is queued goes out before the server stops (bounded: a client that does not read is cut).
    for (int i = 0; i < 200 && !server_->Idle(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    sum_.server = server_->stats();
    server_->Stop();
    return sum_;
  }

  std::string url() const { return server_->url(); }

 private:
  // Waits for a message's time on the playback clock, answering the controls meanwhile.
  Status WaitUntil(int64_t t) {
    for (;;) {
      if (Stopped()) return CancelledError("interrupted");
      bool paused;
      {
        std::lock_guard<std::mutex> l(controls_.mu);
        if (controls_.seek_s) return CancelledError(kSeekRequested);
        if (controls_.changed) {
          controls_.changed = false;
          rate_ = controls_.rate;
          wall0_ = Clock::now(), log0_ = position_ns_;
        }
        paused = controls_.paused;
      }
      if (paused) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        wall0_ = Clock::now(), log0_ = position_ns_;
        continue;
      }
      const auto due = wall0_ + std::chrono::nanoseconds(static_cast<int64_t>(static_cast<double>(t - log0_) / rate_));
      const auto now = Clock::now();
      if (due <= now) return Status::Ok();
      std::this_thread::sleep_for(std::min<Clock::duration>(due - now, std::chrono::milliseconds(20)));
    }
  }

  const formats::LogReader& reader_;
  const PlayOptions& o_;
  const double duration_s_;
  const int64_t first_ns_;
  Controls controls_;
  std::unique_ptr<FoxgloveServer> server_;
  std::map<uint16_t, uint32_t> channel_of_;  // The log's channel id -> the server's.
  PlaySummary sum_;
  // The playback clock: log time log0_ was at wall time wall0_; rate_ log seconds a second.
  Clock::time_point wall0_, next_time_;
  int64_t log0_ = 0, position_ns_ = 0;
  double rate_ = 1;
};

}  // namespace

Result<PlaySummary> ServeLog(const std::string& path, ServerOptions server_options, const PlayOptions& o) {
  if (!(o.rate > 0 && o.rate <= 100)) return InvalidArgumentError(fmt::format("--rate {} must be in (0, 100]", o.rate));
  OMNI_ASSIGN_OR_RETURN(auto reader, formats::LogReader::Open(path));
  if (const std::string d = reader->Damage(); !d.empty()) LogWarning("{}: damaged ({}); serving what reads", path, d);
  const auto [first_ns, last_ns] = reader->MessageSpan();
  const double duration_s = static_cast<double>(last_ns - first_ns) * 1e-9;
  if (o.start_s < 0 || o.start_s > duration_s) return InvalidArgumentError(fmt::format("--start {} s: the log is {:.3f} s long", o.start_s, duration_s));
  Player player(*reader, o, duration_s, first_ns);
  OMNI_RETURN_IF_ERROR(player.Start(path, std::move(server_options)));
  if (o.on_ready) o.on_ready(player.url());
  if (o.wait_for_client && !player.WaitForSubscriber()) return player.Finish();
  std::optional<double> from_s = o.start_s;
  while (from_s) {
    const Status pass = player.Pass(*from_s);
    if (pass.ok()) {
      from_s = player.AtEnd(last_ns);
    } else if (pass.message() == kSeekRequested) {
      from_s = player.Seek();
    } else if (pass.code() == StatusCode::kCancelled) {
      break;  // Interrupted.
    } else {
      player.Finish();
      return pass;
    }
  }
  return player.Finish();
}

}  // namespace omni::viewer
