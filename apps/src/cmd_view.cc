// omni view LOG [--view [ADDR:]PORT] [--rate R] [--loop | --once] [--layout]
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/viewer/log_player.h"
#include "signals.h"

namespace omni::apps {

void RegisterViewCommands(CLI::App& app, int* exit_code) {
  struct Args {
    std::string log, view = "8765";
    viewer::PlayOptions play;
    bool once = false, no_wait = false, layout = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("view", std::string(CommandSummary("view")));
  cmd->add_option("LOG", a->log, "log (.mcap) to serve");
  cmd->add_option("--view", a->view, "[ADDR:]PORT to serve on (127.0.0.1 unless an address is given; 0.0.0.0 for every interface)")->capture_default_str();
  cmd->add_option("--rate", a->play.rate, "playback speed against real time (0 < R <= 100; the client's playback.rate parameter changes it)")
      ->capture_default_str();
  cmd->add_option("--start", a->play.start_s, "start this many seconds into the log")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--loop", a->play.loop, "start again at the end");
  cmd->add_flag("--once", a->once, "exit at the end of the log (default: wait there for a seek or Ctrl-C)");
  cmd->add_flag("--no-wait", a->no_wait, "start the clock now, not when a client first subscribes");
  cmd->add_flag("--layout", a->layout, "print where the shipped Foxglove layouts are (logs; live views) and how to load them, and exit");
  cmd->footer(
      "Open Foxglove (or Lichtblick): Open connection -> Foxglove WebSocket -> ws://localhost:8765, then Layouts -> Import the file --layout names.\n"
      "Controls are parameters: playback.paused, playback.rate, playback.seek_s (seconds from the start). From another machine: ssh -L 8765:localhost:8765 "
      "ROBOT.");
  cmd->callback([=] {
    if (a->layout) {
      Result<std::string> logs = ResolveDataFile("hw/omninxt/foxglove_layout.json");
      Result<std::string> live = ResolveDataFile("hw/omninxt/foxglove_layout_live.json");
      if (!logs.ok() || !live.ok()) {
        LogError("{}", (logs.ok() ? live : logs).status().message());
        *exit_code = 1;
        return;
      }
      std::cout << "logs and omni view:         " << *logs << "\nomni record / live --view:  " << *live
                << "\nFoxglove / Lichtblick: Layouts (top left) -> Import from file... -> the file (docs/guide/view.md).\n";
      return;
    }
    if (a->log.empty()) {
      LogError("omni view: a LOG to serve (or --layout)");
      *exit_code = kExitUsage;
      return;
    }
    Result<std::pair<std::string, uint16_t>> addr = viewer::ParseViewAddress(a->view);
    if (!addr.ok()) {
      LogError("{}", addr.status().message());
      *exit_code = kExitUsage;
      return;
    }
    viewer::ServerOptions so;
    so.address = addr->first;
    so.port = addr->second;
    a->play.exit_at_end = a->once;
    a->play.wait_for_client = !a->no_wait;
    CatchStopSignals();
    a->play.interrupted = [] { return StopRequested().load(); };
    a->play.on_ready = [&](const std::string& url) {
      LogInfo("serving {} on {} ({}); Ctrl-C stops", a->log, url, a->no_wait ? "playing" : "the clock starts when a client subscribes");
    };
    Result<viewer::PlaySummary> s = viewer::ServeLog(a->log, so, a->play);
    if (!s.ok()) {
      LogError("{}", s.status().message());
      *exit_code = 1;
      return;
    }
    LogInfo("{} messages served in {} pass(es) to {} client(s); {} frames sent, {} dropped for slow clients, {} bad client messages answered", s->messages,
            s->passes, s->server.connections, s->server.sent, s->server.dropped_slow + s->server.dropped_outbox, s->server.bad_client_messages);
  });
}

}  // namespace omni::apps
