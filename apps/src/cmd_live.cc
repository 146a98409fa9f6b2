// omni live --replay LOG [--rate R | --lockstep] [--config live.yaml]
#include <iostream>
#include <memory>

#include "args.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/live/live.h"
#include "signals.h"

namespace omni::apps {

void RegisterLiveCommands(CLI::App& app, int* exit_code) {
  struct Args {
    live::LiveOptions o;
    std::string vio_config, depth_config, cameras;
    bool no_depth = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("live", "Run Omni-VINS and Omni-Depth live: stages on threads, ODOMETRY to the flight controller, a status line each second");
  cmd->add_option("--replay", a->o.replay_log, "play this log as if live (the source)")->required();
  cmd->add_option("--rate", a->o.rate, "replay speed (1: real time)");
  cmd->add_flag("--lockstep", a->o.lockstep, "no clock: each frame set through every stage before the next (equals omni vio)");
  cmd->add_option("--vio-config", a->vio_config, "VIO YAML (omni vio --dump-config)");
  cmd->add_option("--depth-config", a->depth_config, "depth YAML (omni depth --dump-config)");
  cmd->add_flag("--no-depth", a->no_depth, "VIO only");
  cmd->add_option("--cameras", a->cameras, "VIO cameras, e.g. 0,1 (default: all)");
  cmd->add_option("--mavlink", a->o.mavlink, "ODOMETRY out: udp:HOST:PORT (e.g. udp:127.0.0.1:14540) or serial:PATH:BAUD");
  cmd->add_option("--odometry-rate", a->o.odometry_rate_hz, "IMU-propagated ODOMETRY between frames, Hz (0: frames only)");
  cmd->add_option("--out", a->o.out_tum, "VIO trajectory at every frame (TUM)");
  cmd->add_option("--out-cloud", a->o.out_cloud, "world cloud at the end (.ply / .pcd)");
  cmd->add_option("--out-log", a->o.out_log, "results log: /vio/odometry, /vio/odometry_imu, /depth/points");
  cmd->footer("Depth drops frame sets when it falls behind (counted); VIO never does. Ctrl-C stops the source and finishes what is queued.");
  cmd->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    if (!a->vio_config.empty()) {
      Status s = LoadOptionsYaml(a->vio_config, &a->o.vio);
      if (!s.ok()) return fail(s);
    }
    if (!a->depth_config.empty()) {
      Status s = LoadOptionsYaml(a->depth_config, &a->o.depth_config);
      if (!s.ok()) return fail(s);
    }
    a->o.depth = !a->no_depth;
    if (Status s = ParseCameraList(a->cameras, &a->o.cameras); !s.ok()) return fail(s);
    CatchStopSignals();
    a->o.stop = &StopRequested();
    Result<live::LiveSummary> r = live::RunLive(a->o, [](const live::LiveStatus& st) { std::cerr << st.ToLine() << std::endl; });
    if (!r.ok()) return fail(r.status().WithContext(a->o.replay_log));
    std::cout << r->ToText();
  });
}

}  // namespace omni::apps
