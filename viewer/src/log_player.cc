#include "omni/viewer/log_player.h"

#include <chrono>
#include <cmath>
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

// The controls, set from the server thread, read by the playback loop.
struct Controls {
  std::mutex mu;
  double rate = 1;
  bool paused = false;
  std::optional<double> seek_s;
  bool changed = false;  // Rate or pause: re-anchor the clock.
};

Parameter Number(const std::string& name, double v) {
  Parameter p;
  p.name = name;
  p.number = v;
  return p;
}

// A stop of the message loop that is not an error: a seek, the end of a pass, an interrupt.
constexpr const char* kSeekRequested = "seek requested";

}  // namespace

Result<PlaySummary> ServeLog(const std::string& path, ServerOptions server_options, const PlayOptions& o) {
  if (!(o.rate > 0 && o.rate <= 100)) return InvalidArgumentError(fmt::format("--rate {} must be in (0, 100]", o.rate));
  OMNI_ASSIGN_OR_RETURN(auto reader, formats::LogReader::Open(path));
  if (const std::string d = reader->Damage(); !d.empty()) LogWarning("{}: damaged ({}); serving what reads", path, d);
  const auto [first_ns, last_ns] = reader->MessageSpan();
  const double duration_s = static_cast<double>(last_ns - first_ns) * 1e-9;
  if (o.start_s < 0 || o.start_s > duration_s) return InvalidArgumentError(fmt::format("--start {} s: the log is {:.3f} s long", o.start_s, duration_s));

  Controls controls;
  controls.rate = o.rate;
  Parameter paused;
  paused.name = kPaused;
  paused.type = Parameter::Type::kBool;
  Parameter log_name;
  log_name.name = "log";
  log_name.type = Parameter::Type::kString;
  log_name.string = path;
  server_options.parameters = {
      Number(kRate, o.rate), paused, Number(kSeek, o.start_s), Number(kPosition, o.start_s), Number("playback.duration_s", duration_s), log_name};
  server_options.writable = {kRate, kPaused, kSeek};
  server_options.time = true;
  server_options.on_set_parameter = [&controls, duration_s](const Parameter& p) -> Status {
    std::lock_guard<std::mutex> l(controls.mu);
    if (p.name == kRate) {
      if (!(p.number > 0 && p.number <= 100)) return InvalidArgumentError(fmt::format("{} must be in (0, 100]", p.number));
      controls.rate = p.number;
    } else if (p.name == kPaused) {
      controls.paused = p.boolean;
    } else if (p.name == kSeek) {
      if (!(p.number >= 0 && p.number <= duration_s)) return InvalidArgumentError(fmt::format("{} s is outside the log (0 .. {:.3f} s)", p.number, duration_s));
      controls.seek_s = p.number;
    }
    controls.changed = true;
    return Status::Ok();
  };
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<FoxgloveServer> server, FoxgloveServer::Start(server_options));
  std::map<uint16_t, uint32_t> channel_of;  // The log's channel id -> the server's.
  for (const auto& [id, ch] : reader->mcap().channels()) {
    const auto s = reader->mcap().schemas().find(ch.schema_id);
    const std::string schema_name = s == reader->mcap().schemas().end() ? "" : s->second.name;
    const std::string schema = s == reader->mcap().schemas().end() ? "" : s->second.data;
    const std::string schema_encoding = s == reader->mcap().schemas().end() ? "" : s->second.encoding;
    channel_of[id] = server->AddChannel(ch.topic, schema_name, schema, ch.message_encoding, schema_encoding, ch.topic == formats::kTfStaticTopic);
  }
  if (o.on_ready) o.on_ready(server->url());
  const auto stop = [&] { return o.interrupted && o.interrupted(); };
  // The clock starts with the first subscription (and the ones a client sends right after it).
  while (o.wait_for_client && server->stats().subscriptions == 0) {
    if (stop()) return PlaySummary{0, 0, server->stats()};
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (o.wait_for_client) std::this_thread::sleep_for(std::chrono::milliseconds(300));

  PlaySummary sum;
  double from_s = o.start_s;
  for (;;) {
    // One pass from `from_s`: the clock anchored at the first message, re-anchored on every change.
    Clock::time_point wall0 = Clock::now();
    int64_t log0 = first_ns + static_cast<int64_t>(from_s * 1e9);
    double rate;
    {
      std::lock_guard<std::mutex> l(controls.mu);
      rate = controls.rate;
      controls.changed = false;
    }
    Clock::time_point next_time = wall0;
    int64_t position_ns = log0;
    formats::McapIndexedReader::MessageFilter filter;
    filter.start_time = static_cast<uint64_t>(log0);
    const Status read = reader->mcap().ReadMessages(filter, [&](const formats::mcap::Channel& ch, const formats::mcap::Message& m) -> Status {
      const int64_t t = static_cast<int64_t>(m.log_time);
      for (;;) {  // Wait for the message's time, answering the controls meanwhile.
        if (stop()) return CancelledError("interrupted");
        bool is_paused;
        {
          std::lock_guard<std::mutex> l(controls.mu);
          if (controls.seek_s) return CancelledError(kSeekRequested);
          if (controls.changed) {
            controls.changed = false;
            rate = controls.rate;
            wall0 = Clock::now(), log0 = position_ns;
          }
          is_paused = controls.paused;
        }
        if (is_paused) {
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          wall0 = Clock::now(), log0 = position_ns;
          continue;
        }
        const auto due = wall0 + std::chrono::nanoseconds(static_cast<int64_t>(static_cast<double>(t - log0) / rate));
        const auto now = Clock::now();
        if (due <= now) break;
        std::this_thread::sleep_for(std::min<Clock::duration>(due - now, std::chrono::milliseconds(20)));
      }
      position_ns = t;
      server->Publish(channel_of[ch.id], t, m.data);
      ++sum.messages;
      if (Clock::now() >= next_time) {  // The clock for the client's timeline, 20 Hz; position 2 Hz.
        server->PublishTime(t);
        next_time = Clock::now() + std::chrono::milliseconds(50);
        const double pos = static_cast<double>(t - first_ns) * 1e-9;
        if (sum.messages % 10 == 0) server->UpdateParameter(Number(kPosition, pos));
        if (o.progress) o.progress(pos, duration_s);
      }
      return Status::Ok();
    });
    if (!read.ok() && read.message() != kSeekRequested) {
      if (read.code() == StatusCode::kCancelled) break;  // Interrupted.
      return read;
    }
    std::optional<double> seek;
    {
      std::lock_guard<std::mutex> l(controls.mu);
      seek = controls.seek_s;
      controls.seek_s.reset();
    }
    if (seek) {
      server->ClearQueue();
      from_s = *seek;
      continue;
    }
    ++sum.passes;
    server->PublishTime(last_ns);
    server->UpdateParameter(Number(kPosition, duration_s));
    if (o.loop) {
      from_s = 0;
      continue;
    }
    if (o.exit_at_end) break;
    // At the end: wait for a seek (or an interrupt).
    const auto seek_pending = [&] {
      std::lock_guard<std::mutex> l(controls.mu);
      return controls.seek_s.has_value();
    };
    while (!stop() && !seek_pending()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (stop()) break;
    std::lock_guard<std::mutex> l(controls.mu);
    from_s = *controls.seek_s;
    controls.seek_s.reset();
  }
  // What is queued goes out before the server stops (bounded: a client that does not read is cut).
  for (int i = 0; i < 200 && !server->Idle(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  sum.server = server->stats();
  server->Stop();
  return sum;
}

}  // namespace omni::viewer
