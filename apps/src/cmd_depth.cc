// omni depth LOG --out-cloud CLOUD.ply [--poses TRAJ | --poses-topic T] [--octomap MAP.bt] ...
#include <iostream>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/depth/batch_depth.h"
#include "progress.h"

namespace omni::apps {

void RegisterDepthCommands(CLI::App& app, int* exit_code) {
  struct Args {
    depth::BatchDepthOptions o;
    std::string config, backend, model;
    bool dump_config = false, dump_markdown = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("depth", std::string(CommandSummary("depth")));
  cmd->add_option("log", a->o.log_path, "input log (.mcap)");
  cmd->add_option("--poses", a->o.poses_path, "T_world_imu trajectory (TUM as omni vio writes it, EuRoC or mocap CSV) for the world cloud and map");
  cmd->add_option("--poses-topic", a->o.poses_topic, "or a pose topic in the log (e.g. /vio/odometry)");
  cmd->add_option("--config", a->config, "depth YAML (see --dump-config)");
  cmd->add_option("--backend", a->backend, "disparity backend: sgbm or onnx (overrides the config)");
  cmd->add_option("--model", a->model, "ONNX stereo model for --backend onnx");
  cmd->add_option("--out-cloud", a->o.out_cloud, "world cloud, voxel-downsampled (.ply, .pcd or .las)");
  cmd->add_flag("--pcd-compression", a->o.cloud_format.pcd_compressed, "write a .pcd cloud as binary_compressed (LZF, PCL's default)");
  cmd->add_option("--out-octomap", a->o.octomap_path, "OctoMap occupancy map (.bt: octovis, octomap_server)");
  AddRenamedOption(cmd, "--octomap", "--out-octomap", &a->o.octomap_path);
  cmd->add_option("--depth-dir", a->o.depth_dir, "per-pair depth maps (OpenEXR, metres) under DIR/pair_<l>-<r>/");
  cmd->add_option("--every", a->o.every, "process every n-th frame set")->capture_default_str();
  cmd->add_option("--out-log", a->o.out_log, "body-frame clouds per frame set (PointCloud2 on /depth/points)");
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
    const auto overrides = [&](depth::DepthConfig* c) {
      if (!a->backend.empty()) c->depth.backend = a->backend;
      if (!a->model.empty()) c->depth.onnx.model = a->model;
    };
    if (a->dump_markdown) {
      std::cout << DumpOptionsMarkdown(depth::DepthConfig{});
      return;
    }
    if (!ConfigureFromFlags<depth::DepthConfig>("omni depth", a->config, a->dump_config, &a->o.config, overrides, exit_code)) return;
    if (a->o.log_path.empty()) return fail(InvalidArgumentError("omni depth: no input log given"));
    ProgressBar bar("depth");
    a->o.progress = [&](int64_t done, int64_t span) { bar.Update(span > 0 ? static_cast<double>(done) / span : 0); };
    Result<depth::BatchDepthSummary> r = depth::RunBatchDepth(a->o);
    bar.Finish();
    if (!r.ok()) return fail(r.status().WithContext(a->o.log_path));
    std::cout << r->BriefReport();
  });
}

}  // namespace omni::apps
