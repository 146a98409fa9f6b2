#pragma once
// Flag values the commands share.
#include <cstdlib>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/core/status.h"

namespace omni::apps {

// "0,1,3" -> {0, 1, 3}; "" -> {} (all cameras).
inline Status ParseCameraList(const std::string& text, std::vector<int>* out) {
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0) return InvalidArgumentError("--cameras: '" + item + "' is not a camera index");
    out->push_back(static_cast<int>(v));
  }
  return Status::Ok();
}

// The configuration step of the kernel commands (omni vio, omni depth): --config FILE read into
// *config over the defaults, then the command's own flags (`overrides`), then --dump-config prints
// the result. False where the command ends here: dumped, or an error logged and *exit_code = 1.
template <typename Config>
bool ConfigureFromFlags(const char* command, const std::string& config_path, bool dump_config, Config* config,
                        const std::function<void(Config*)>& overrides, int* exit_code) {
  if (!config_path.empty()) {
    if (Status s = LoadOptionsYaml(config_path, config); !s.ok()) {
      LogError("{}", s.message());
      *exit_code = 1;
      return false;
    }
  }
  overrides(config);
  if (dump_config) {
    std::cout << "# " << command << " configuration (" << (config_path.empty() ? "defaults" : config_path) << ")\n"
              << DumpOptionsYaml(*config);
    return false;
  }
  return true;
}

}  // namespace omni::apps
