// omni vio LOG --out TRAJ.tum [--config vio.yaml] [--cameras 0,1,2,3] [--out-log RESULTS.mcap]
//          [--estimate-extrinsics] [--estimate-time-offset] [--out-camchain CAMCHAIN.yaml]
#include <iostream>
#include <sstream>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/vio/batch_vio.h"
#include "progress.h"

namespace omni::apps {

void RegisterVioCommands(CLI::App& app, int* exit_code) {
  struct Args {
    vio::BatchVioOptions o;
    std::string config, cameras;
    bool dump_config = false, dump_markdown = false, estimate_extrinsics = false, estimate_time_offset = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("vio", std::string(CommandSummary("vio")));
  cmd->add_option("log", a->o.log_path, "input log (.mcap)");
  cmd->add_option("--config", a->config, "VIO YAML (see --dump-config)");
  cmd->add_option("--camchain", a->o.camchain, "Kalibr camchain to use instead of the log's camera calibration");
  cmd->add_option("--imu", a->o.imu, "Kalibr IMU noise file to use instead of the log's (hw/omninxt/imu.yaml: the reference rig's)");
  cmd->add_option("--cameras", a->cameras, "camera indices to use, e.g. 0,1 (default: all)");
  cmd->add_option("--start", a->o.start_s, "skip the first S seconds of the log (e.g. to start in flight)");
  cmd->add_option("--out", a->o.out_tum, "trajectory T_world_imu at every frame (TUM, IMU clock)");
  cmd->add_option("--out-log", a->o.out_log, "results log: /vio/odometry, /vio/odometry_imu, /vio/landmarks, /vio/tracks");
  cmd->add_flag("--estimate-extrinsics", a->estimate_extrinsics, "refine the cameras' extrinsics online (estimator.estimate_extrinsics)");
  cmd->add_flag("--estimate-time-offset", a->estimate_time_offset, "estimate the camera-IMU time offset online (estimator.estimate_time_offset)");
  cmd->add_option("--out-camchain", a->o.out_camchain, "the rig's calibration with the online estimate (Kalibr camchain YAML)");
  cmd->add_flag("--oracle-tracks", a->o.oracle_tracks,
                "features from the simulator's exact observations (/sim/tracks of omni sim --oracle-tracks) instead of the tracker");
  cmd->add_option("--oracle-noise", a->o.oracle_noise_px,
                  "white noise on the oracle's observations, tracking-image px per axis (an unbiased tracker of that accuracy; with --oracle-tracks)");
  cmd->add_option("--oracle-seed", a->o.oracle_seed, "seed of --oracle-noise (each observation's noise depends on it, its stamp, camera and point only)");
  cmd->add_flag("--strict", a->o.strict,
                "stop at a message that does not decode (default: skip it, count it, name it in the summary), refuse a rig whose T_cn_cnm1 chain contradicts "
                "its T_cam_imu (default: warn)");
  cmd->add_flag("--allow-damaged", a->o.allow_damaged,
                "process a damaged log (cut off, bad CRCs) as far as it can be read instead of refusing it (better: omni recover it first)");
  cmd->add_flag("--dump-config", a->dump_config, "print every option with its default and exit");
  AddDumpConfigMarkdown(cmd, &a->dump_markdown);
  cmd->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    const auto overrides = [&](vio::VioConfig* c) {
      if (a->estimate_extrinsics) c->estimator.estimate_extrinsics = true;
      if (a->estimate_time_offset) c->estimator.estimate_time_offset = true;
    };
    if (a->dump_markdown) {
      std::cout << DumpOptionsMarkdown(vio::VioConfig{});
      return;
    }
    if (!ConfigureFromFlags<vio::VioConfig>("omni vio", a->config, a->dump_config, &a->o.config, overrides, exit_code)) return;
    if (a->o.log_path.empty()) return fail(InvalidArgumentError("omni vio: no input log given"));
    if (Status s = ParseCameraList(a->cameras, &a->o.cameras); !s.ok()) return fail(s);
    ProgressBar bar("vio");
    a->o.progress = [&](int64_t done, int64_t span, const std::string& detail) { bar.Update(span > 0 ? static_cast<double>(done) / span : 0, detail); };
    Result<vio::BatchVioSummary> r = vio::RunBatchVio(a->o);
    bar.Finish();
    if (!r.ok()) return fail(r.status().WithContext(a->o.log_path));
    std::cout << r->BriefReport();
  });
}

}  // namespace omni::apps
