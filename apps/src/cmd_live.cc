// omni live --config live.yaml [--record FLIGHT.mcap] [--duration S] | --replay LOG [--rate R | --lockstep]
#include <signal.h>

#include <filesystem>
#include <iostream>
#include <memory>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/live/live.h"
#include "omni/recorder/record_writer.h"
#include "signals.h"

namespace omni::apps {

void RegisterLiveCommands(CLI::App& app, int* exit_code) {
  struct Args {
    live::LiveOptions o;
    std::string config, vio_config, depth_config, cameras;
    bool no_depth = false, dump_config = false, dump_markdown = false, force = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("live", std::string(CommandSummary("live")));
  cmd->add_option("--config", a->config, "live YAML: the recorder's sources and the pipeline (hw/omninxt/live.yaml; every field: --dump-config)");
  cmd->add_option("--record", a->o.record_out, "with --config: record the raw data and the results into this log");
  cmd->add_option("--duration", a->o.duration_s,
                  "stop after S seconds (with --replay: S seconds of the log from its start; default: until Ctrl-C / SIGTERM or the log's end)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--force", a->force, "overwrite an existing --record");
  cmd->add_flag("--dump-config", a->dump_config, "print every live.yaml field with its default and exit");
  AddDumpConfigMarkdown(cmd, &a->dump_markdown);
  cmd->add_option("--replay", a->o.replay_log, "or play this log as if live (the source)");
  cmd->add_option("--rate", a->o.rate, "replay speed (1: real time)");
  cmd->add_flag("--allow-damaged", a->o.allow_damaged,
                "replay a damaged log (cut off, bad CRCs) as far as it can be read instead of refusing it (better: omni recover it first)");
  cmd->add_flag("--lockstep", a->o.lockstep, "no clock: each frame set through every stage before the next (equals omni vio)");
  cmd->add_option("--vio-config", a->vio_config, "VIO YAML (omni vio --dump-config; overrides live.vio_config)");
  cmd->add_option("--depth-config", a->depth_config, "depth YAML (omni depth --dump-config; overrides live.depth_config)");
  cmd->add_flag("--no-depth", a->no_depth, "VIO only");
  cmd->add_option("--cameras", a->cameras, "VIO cameras, e.g. 0,1 (default: all)");
  cmd->add_option("--mavlink", a->o.mavlink, "ODOMETRY out: udp:HOST:PORT (e.g. udp:127.0.0.1:14540) or serial:PATH:BAUD");
  cmd->add_option("--odometry-rate", a->o.odometry_rate_hz, "IMU-propagated ODOMETRY between frames, Hz (0: frames only)");
  cmd->add_option("--out", a->o.out_tum, "VIO trajectory at every frame (TUM)");
  cmd->add_option("--out-cloud", a->o.out_cloud, "world cloud at the end (.ply / .pcd)");
  cmd->add_option("--out-octomap", a->o.out_octomap, "OctoMap at the end (.bt: octovis, octomap_server)");
  cmd->add_option("--map-interval", a->o.map_interval_s, "the map as it grows: /map/points in the results and the map files rewritten every S seconds")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--view", a->o.view,
                  "[ADDR:]PORT: a Foxglove WebSocket view of the flight (camera previews, IMU, odometry, tracks, map, diagnostics; 127.0.0.1 unless an "
                  "address is given)");
  cmd->add_option("--view-preview-hz", a->o.view_preview_hz, "--view: camera previews per second")->capture_default_str();
  cmd->add_option("--view-preview-width", a->o.view_preview_width, "--view: preview width in pixels")->capture_default_str();
  cmd->add_option("--out-log", a->o.out_log, "results log: /vio/odometry, /vio/odometry_imu, /depth/points, /map/points");
  cmd->footer(
      "Depth drops frame sets when it falls behind (counted); VIO never does. Ctrl-C stops the source and finishes what is queued.\n"
      "Camera, IMU and disk faults are reported on the status line (capture: ..., vio: ...) and in the summary; the run goes on.");
  cmd->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    if (a->dump_markdown) {
      std::cout << DumpOptionsMarkdown(live::LiveConfigFile{});
      return;
    }
    if (a->dump_config) {
      std::cout << "# omni live configuration (defaults)\n" << DumpOptionsYaml(live::LiveConfigFile{});
      return;
    }
    if (!a->config.empty()) {
      if (Status s = live::LoadLiveConfig(a->config, &a->o); !s.ok()) return fail(s);
    }
    if (!a->o.record_out.empty() && !a->force && (std::filesystem::exists(a->o.record_out) || std::filesystem::exists(a->o.record_out + ".partial"))) {
      return fail(InvalidArgumentError(a->o.record_out + ": exists already (a recording is never overwritten without --force)"));
    }
    if (!a->vio_config.empty()) {
      Status s = LoadOptionsYaml(a->vio_config, &a->o.vio);
      if (!s.ok()) return fail(s);
    }
    if (!a->depth_config.empty()) {
      Status s = LoadOptionsYaml(a->depth_config, &a->o.depth_config);
      if (!s.ok()) return fail(s);
    }
    if (a->no_depth) a->o.depth = false;
    if (Status s = ParseCameraList(a->cameras, &a->o.cameras); !s.ok()) return fail(s);
    CatchStopSignals();
    a->o.stop = &StopRequested();
    if (a->o.capture) {
      recorder::KeepFreedMemory();
      signal(SIGPIPE, SIG_IGN);
      signal(SIGXFSZ, SIG_IGN);  // A file-size limit fails the write (EFBIG) instead of killing us.
    }
    Result<live::LiveSummary> r = live::RunLive(a->o, [](const live::LiveStatus& st) { std::cerr << st.ToLine() << std::endl; });
    if (!r.ok()) return fail(a->o.capture ? r.status() : r.status().WithContext(a->o.replay_log));
    std::cout << r->ToText();
  });
}

}  // namespace omni::apps
