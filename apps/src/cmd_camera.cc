// omni camera project|unproject --camchain FILE --cam N --points IN.csv [--out OUT.csv]
#include <fmt/format.h>

#include <cmath>
#include <iostream>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/csv.h"
#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/rig.h"

namespace omni::apps {
namespace {

struct CameraArgs {
  std::string calib;
  int cam = 0;
  std::string points;
  std::string out;
};

// Loads the camera, maps every row of the input through `fn`, writes the output (all or nothing).
int Run(const CameraArgs& a, int in_cols, const std::function<std::string(const CameraModel&, const std::vector<double>&)>& fn) {
  if (Status s = RequireFlag(a.calib, "--camchain"); !s.ok()) {
    LogError("{}", s.message());
    return kExitUsage;
  }
  Result<Rig> rig = LoadCalibration(a.calib);
  if (!rig.ok()) {
    LogError("{}", rig.status().message());
    return 1;
  }
  if (a.cam < 0 || a.cam >= rig->num_cameras()) {
    LogError("--cam {}: {} has {}", a.cam, a.calib, ListRigCameras(*rig));
    return 1;
  }
  NumericTableOptions opts;
  opts.expected_columns = in_cols;
  Result<NumericTable> table = ReadNumericTable(a.points, opts);
  if (!table.ok()) {
    LogError("{}", table.status().message());
    return 1;
  }
  const CameraModel& model = *rig->cameras[a.cam].model;
  std::string out;
  for (const auto& row : table->rows) out += fn(model, row);
  if (a.out.empty()) {
    std::cout << out;
    return 0;
  }
  const Status s = WriteFileAtomically(a.out, out);
  if (!s.ok()) {
    LogError("{}", s.message());
    return 1;
  }
  LogInfo("{} row(s) written to {}", table->rows.size(), a.out);
  return 0;
}

void AddCommon(CLI::App* cmd, CameraArgs* a, const char* points_help) {
  cmd->add_option("--camchain", a->calib, "rig calibration (Kalibr camchain, Basalt JSON, camodocal, EuRoC sensor.yaml, ...)");
  AddRenamedOption(cmd, "--calib", "--camchain", &a->calib);
  cmd->add_option("--cam", a->cam, "camera index in the rig")->capture_default_str();
  cmd->add_option("--points", a->points, points_help)->required();
  cmd->add_option("--out", a->out, "output CSV (default: standard output)");
}

}  // namespace

void RegisterCameraCommands(CLI::App& app, int* exit_code) {
  CLI::App* camera = app.add_subcommand("camera", std::string(CommandSummary("camera")));
  camera->require_subcommand(1);

  auto pa = std::make_shared<CameraArgs>();
  CLI::App* project = camera->add_subcommand("project",
                                             "Project camera-frame points (x,y,z in metres per line) to pixels (u,v per line; nan,nan "
                                             "outside the model's valid domain)");
  AddCommon(project, pa.get(), "input CSV with x,y,z per line (a header line is allowed)");
  project->callback([=] {
    *exit_code = Run(*pa, 3, [](const CameraModel& m, const std::vector<double>& r) {
      Eigen::Vector2d uv;
      if (!m.Project(Eigen::Vector3d(r[0], r[1], r[2]), &uv)) return std::string("nan,nan\n");
      return fmt::format("{:.17g},{:.17g}\n", uv.x(), uv.y());
    });
  });

  auto ua = std::make_shared<CameraArgs>();
  CLI::App* unproject = camera->add_subcommand("unproject",
                                               "Unproject pixels (u,v per line) to unit rays (x,y,z per line; nan,nan,nan outside the "
                                               "model's valid domain)");
  AddCommon(unproject, ua.get(), "input CSV with u,v per line (a header line is allowed)");
  unproject->callback([=] {
    *exit_code = Run(*ua, 2, [](const CameraModel& m, const std::vector<double>& r) {
      Eigen::Vector3d ray;
      if (!m.Unproject(Eigen::Vector2d(r[0], r[1]), &ray)) return std::string("nan,nan,nan\n");
      return fmt::format("{:.17g},{:.17g},{:.17g}\n", ray.x(), ray.y(), ray.z());
    });
  });
}

}  // namespace omni::apps
