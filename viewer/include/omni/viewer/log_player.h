#pragma once
// `omni view LOG`: a recorded log served over the Foxglove WebSocket protocol, every channel with
// the schema and the CDR bytes the log holds, in log-time order at a chosen rate, with the
// protocol's time messages and writable parameters for the controls:
//
//   playback.rate    (number, > 0 and <= 100)  speed against real time
//   playback.paused  (bool)
//   playback.seek_s  (number)  seconds from the log's start: jump there
//   playback.position_s, playback.duration_s, log  (read-only)
//
//   PlayOptions po;  po.rate = 2.0;
//   OMNI_ASSIGN_OR_RETURN(PlaySummary s, ServeLog("flight.mcap", server_options, po));

#include <functional>
#include <string>

#include "omni/core/status.h"
#include "omni/viewer/server.h"

namespace omni::viewer {

struct PlayOptions {
  double rate = 1.0;
  double start_s = 0.0;                                  // From the log's first message.
  bool loop = false;                                     // Start again at the end.
  bool exit_at_end = false;                              // Return after one pass (scripts); else wait at the end for a seek.
  bool wait_for_client = true;                           // Start the clock when a client first subscribes.
  std::function<bool()> interrupted;                     // Polled: true stops the playback.
  std::function<void(const std::string& url)> on_ready;  // Once listening.
  std::function<void(double position_s, double duration_s)> progress;
};

struct PlaySummary {
  uint64_t messages = 0;  // Handed to the server.
  int passes = 0;         // Whole passes through the log.
  ServerStats server;
};

Result<PlaySummary> ServeLog(const std::string& path, ServerOptions server, const PlayOptions& o);

}  // namespace omni::viewer
