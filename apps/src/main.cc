// The `omni` command: parses flags and dispatches to a subcommand; the work is in the libraries.
#include <CLI/CLI.hpp>

#include "commands.h"
#include "omni/core/data_files.h"
#include "omni/core/logging.h"

int main(int argc, char** argv) {
  CLI::App app{"OmniKit: tools for omnidirectional aerial robots (four fisheye cameras + IMU)"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "debug, info, warning, error or off")->capture_default_str();
  app.set_version_flag("--version", "omni " + omni::OmniKitVersion());
  int exit_code = 0;
  omni::apps::RegisterCalibCommands(app, &exit_code);
  omni::apps::RegisterCameraCommands(app, &exit_code);
  omni::apps::RegisterLogCommands(app, &exit_code);
  omni::apps::RegisterConvertCommands(app, &exit_code);
  omni::apps::RegisterEvalCommands(app, &exit_code);
  omni::apps::RegisterSimCommands(app, &exit_code);
  omni::apps::RegisterDepthCommands(app, &exit_code);
  omni::apps::RegisterVioCommands(app, &exit_code);
  omni::apps::RegisterBatchCommands(app, &exit_code);
  omni::apps::RegisterRecordCommands(app, &exit_code);
  omni::apps::RegisterLiveCommands(app, &exit_code);
  app.parse_complete_callback([&] {
    auto level = omni::LogLevelFromString(log_level);
    if (level.ok()) omni::SetLogLevel(*level);
  });
  CLI11_PARSE(app, argc, argv);
  return exit_code;
}
