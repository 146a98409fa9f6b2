#include "omni/core/data_files.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <system_error>

namespace fs = std::filesystem;

// Set by core/CMakeLists.txt for this file only.
#ifndef OMNI_SOURCE_DATA_DIR
#define OMNI_SOURCE_DATA_DIR ""
#endif
#ifndef OMNI_INSTALL_DATA_SUBDIR
#define OMNI_INSTALL_DATA_SUBDIR "share/omnikit"
#endif
#ifndef OMNI_VERSION
#define OMNI_VERSION "unknown"
#endif

namespace omni {

std::string ExecutablePath() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

std::vector<std::string> DataDirs() {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("OMNIKIT_DATA_DIR"); env != nullptr && *env != '\0') candidates.emplace_back(env);
  const std::string exe = ExecutablePath();
  if (!exe.empty()) candidates.push_back((fs::path(exe).parent_path().parent_path() / OMNI_INSTALL_DATA_SUBDIR).string());
  // Without /proc (a bare chroot) the executable's place is unknown: the package's folder.
  if (exe.empty()) candidates.emplace_back("/usr/" OMNI_INSTALL_DATA_SUBDIR);
  if (*OMNI_SOURCE_DATA_DIR != '\0') candidates.emplace_back(OMNI_SOURCE_DATA_DIR);
  std::vector<std::string> dirs;
  for (const std::string& c : candidates) {
    std::error_code ec;
    if (fs::is_directory(c, ec)) dirs.push_back(fs::path(c).lexically_normal().string());
  }
  return dirs;
}

Result<std::string> ResolveDataFile(const std::string& path) {
  std::error_code ec;
  if (path.empty() || fs::path(path).is_absolute() || fs::exists(path, ec)) return path;
  std::string looked = "the working folder";
  for (const std::string& d : DataDirs()) {
    const fs::path f = fs::path(d) / path;
    if (fs::exists(f, ec)) return f.string();
    looked += ", " + d;
  }
  return NotFoundError("'" + path + "' not found (looked in " + looked + "; set OMNIKIT_DATA_DIR to a folder with hw/)");
}

std::string OmniKitVersion() { return OMNI_VERSION; }

}  // namespace omni
