#pragma once
// Small file helpers shared by every module.

#include <string>

#include "omni/core/status.h"

namespace omni {

// Reads a whole file. Errors name the path.
Result<std::string> ReadFileToString(const std::string& path);

// Writes `content` to `path` through a temporary file in the same folder and a rename, so that a
// reader never sees a half-written file and a failure leaves any previous file intact.
Status WriteFileAtomically(const std::string& path, const std::string& content);

}  // namespace omni
