// omni calib show FILE
// omni calib extract LOG --out CAMCHAIN.yaml [--imu IMU.yaml]
#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/rig.h"
#include "omni/formats/log.h"

#include <iostream>

namespace omni::apps {

void RegisterCalibCommands(CLI::App& app, int* exit_code) {
  CLI::App* calib = app.add_subcommand("calib", std::string(CommandSummary("calib")));
  calib->require_subcommand(1);
  CLI::App* show = calib->add_subcommand(
      "show", "Print a readable summary of a calibration file (Kalibr camchain or IMU YAML, Basalt JSON, "
              "camodocal, EuRoC sensor.yaml): models, resolutions, baselines, field-of-view overlaps");
  auto file = std::make_shared<std::string>();
  auto imu = std::make_shared<std::string>();
  show->add_option("FILE", *file, "calibration file")->required();
  show->add_option("--imu", *imu, "Kalibr IMU noise YAML to show with the cameras");
  show->callback([=] {
    Result<Rig> rig = LoadCalibration(*file);
    if (!rig.ok()) {
      LogError("{}", rig.status().message());
      *exit_code = 1;
      return;
    }
    if (!imu->empty()) {
      Result<ImuNoise> noise = LoadKalibrImu(*imu);
      if (!noise.ok()) {
        LogError("{}", noise.status().message());
        *exit_code = 1;
        return;
      }
      rig->imu = *noise;
    }
    std::cout << *file << ": " << DescribeRig(*rig);
  });

  CLI::App* extract = calib->add_subcommand("extract", "Write the calibration a log carries as Kalibr files (camchain, IMU noise): to edit, "
                                                       "or to pass to Kalibr tools and omni vio --camchain");
  struct ExtractArgs {
    std::string log, camchain, imu;
  };
  auto e = std::make_shared<ExtractArgs>();
  extract->add_option("LOG", e->log, "OmniKit log (.mcap)")->required();
  extract->add_option("--out", e->camchain, "Kalibr camchain YAML to write")->required();
  extract->add_option("--imu", e->imu, "Kalibr IMU noise YAML to write");
  extract->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    auto reader = formats::LogReader::Open(e->log);
    if (!reader.ok()) return fail(reader.status());
    const Result<Rig>& rig = (*reader)->rig();
    if (!rig.ok()) return fail(rig.status().WithContext(e->log));
    if (!e->imu.empty() && !rig->imu) return fail(NotFoundError(e->log + ": the log has no IMU noise parameters"));
    if (Status s = SaveKalibrCamchain(*rig, e->camchain); !s.ok()) return fail(s);
    if (!e->imu.empty()) {
      if (Status s = SaveKalibrImu(*rig->imu, e->imu); !s.ok()) return fail(s);
    }
    std::cout << e->camchain << ": " << rig->num_cameras() << " cameras" << (e->imu.empty() ? "" : ", " + e->imu + ": IMU noise") << "\n";
  });
}

}  // namespace omni::apps
