#pragma once
// Flag values the commands share.
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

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

}  // namespace omni::apps
