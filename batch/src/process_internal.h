#pragma once
// Process helpers shared by the runner's pieces (internal).
#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni::batch::internal {

// Starts argv[0] (a path) with stdout / stderr redirected to the files (may be the same).
Result<pid_t> Spawn(const std::vector<std::string>& argv, const std::string& stdout_path, const std::string& stderr_path);
// The exit code (128 + signal when killed) once the child ended; nothing while it runs.
std::optional<int> TryWait(pid_t pid);
// SIGTERM, up to 10 s to exit, then SIGKILL; returns the exit code.
int Terminate(pid_t pid);

}  // namespace omni::batch::internal
