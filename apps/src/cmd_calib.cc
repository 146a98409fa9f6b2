// omni calib show FILE
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/rig.h"

#include <iostream>

namespace omni::apps {

void RegisterCalibCommands(CLI::App& app, int* exit_code) {
  CLI::App* calib = app.add_subcommand("calib", "Inspect rig calibrations");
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
}

}  // namespace omni::apps
