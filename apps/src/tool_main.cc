// The main of each tool executable omni-<tool> (apps/CMakeLists.txt builds one per group of
// commands, with OMNI_TOOL_REGISTER naming the group's Register*Commands). `omni` executes it with
// its own arguments; it parses them as `omni` always has, knowing only its own commands.
#include <CLI/CLI.hpp>

#include "command_table.h"
#include "commands.h"
#include "omni/core/data_files.h"
#include "omni/core/logging.h"

#ifndef OMNI_TOOL_REGISTER
#error "OMNI_TOOL_REGISTER names the Register*Commands function of this tool"
#endif

int main(int argc, char** argv) {
  CLI::App app{std::string(omni::apps::kOmniDescription)};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "debug, info, warning, error or off")->capture_default_str();
  app.set_version_flag("--version", "omni " + omni::OmniKitVersion());
  int exit_code = 0;
  omni::apps::OMNI_TOOL_REGISTER(app, &exit_code);
  app.parse_complete_callback([&] {
    auto level = omni::LogLevelFromString(log_level);
    if (level.ok()) omni::SetLogLevel(*level);
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own codes (100-114) name its exception classes; a user gets one code for every
    // command-line mistake (command_table.h's kExitCodes), and the message names the flag.
    app.exit(e);
    return omni::apps::kExitUsage;
  }
  return exit_code;
}
