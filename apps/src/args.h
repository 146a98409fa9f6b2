#pragma once
// Flag values the commands share.
#include <cstdlib>

#include <CLI/CLI.hpp>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/core/status.h"

namespace omni::apps {

// An old spelling of a flag, kept for a release without being listed in --help: it sets the same
// variable as the new one and says once that the name changed.
template <typename T>
void AddRenamedOption(CLI::App* cmd, const std::string& old_name, const std::string& new_name, T* variable) {
  cmd->add_option(old_name, *variable)->group("")->each([old_name, new_name](const std::string&) {
    LogWarning("{} is now {} (the old name will go in a later release)", old_name, new_name);
  });
}

// The hidden --dump-config-markdown of the commands with a configuration file: every key as a row
// of docs/reference/config.md (scripts/gen_reference), from the defaults.
inline void AddDumpConfigMarkdown(CLI::App* cmd, bool* flag) {
  cmd->add_flag("--dump-config-markdown", *flag, "print every option as a Markdown table (for the reference) and exit")->group("");
}

// A flag that one of two spellings must give (the new one, or its AddRenamedOption alias).
inline Status RequireFlag(const std::string& value, const std::string& name) {
  if (value.empty()) return InvalidArgumentError(name + " is required (see --help)");
  return Status::Ok();
}

// "0,1,3" -> {0, 1, 3}; "" -> {} (all cameras).
inline Status ParseCameraList(const std::string& text, std::vector<int>* out) {
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 1000) return InvalidArgumentError("--cameras: '" + item + "' is not a camera index (0, 1, ...)");
    out->push_back(static_cast<int>(v));
  }
  return Status::Ok();
}

// The configuration step of the kernel commands (omni vio, omni depth): --config FILE read into
// *config over the defaults, then the command's own flags (`overrides`), then --dump-config prints
// the result. False where the command ends here: dumped, or an error logged and *exit_code = 1.
template <typename Config>
bool ConfigureFromFlags(const char* command, const std::string& config_path, bool dump_config, Config* config, const std::function<void(Config*)>& overrides,
                        int* exit_code) {
  if (!config_path.empty()) {
    if (Status s = LoadOptionsYaml(config_path, config); !s.ok()) {
      LogError("{}", s.message());
      *exit_code = 1;
      return false;
    }
  }
  overrides(config);
  if (dump_config) {
    std::cout << "# " << command << " configuration (" << (config_path.empty() ? "defaults" : config_path) << ")\n" << DumpOptionsYaml(*config);
    return false;
  }
  return true;
}

}  // namespace omni::apps
