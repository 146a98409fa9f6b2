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
#ifndef OMNI_INSTALL_TOOL_SUBDIR
#define OMNI_INSTALL_TOOL_SUBDIR "libexec/omnikit"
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

std::string InstallPrefixOf(const std::string& exe) {
  fs::path dir = fs::path(exe).parent_path();
  // <prefix>/libexec/omnikit/omni-vio: as many levels up as the tool folder has.
  const fs::path tools = fs::path(OMNI_INSTALL_TOOL_SUBDIR);
  fs::path tail;
  for (fs::path d = dir; !d.empty() && d != d.root_path(); d = d.parent_path()) {
    tail = tail.empty() ? d.filename() : d.filename() / tail;
    if (tail == tools) return d.parent_path().string();
    if (std::distance(tail.begin(), tail.end()) >= std::distance(tools.begin(), tools.end())) break;
  }
  return dir.parent_path().string();
}

std::string OmniCommandPath() {
  if (const char* env = std::getenv("OMNIKIT_OMNI"); env != nullptr && *env != '\0') return env;
  const std::string exe = ExecutablePath();
  if (exe.empty()) return "omni";
  // A tool started by hand (omni-batch batch ...): the front beside it, or the installed one.
  if (fs::path(exe).filename().string().rfind("omni-", 0) == 0) {
    for (const fs::path& p : {fs::path(exe).parent_path() / "omni", fs::path(InstallPrefixOf(exe)) / "bin" / "omni"}) {
      if (::access(p.c_str(), X_OK) == 0) return p.string();
    }
  }
  return exe;
}

Result<std::string> FindTool(const std::string& exe, const std::string& tool) {
  const std::string name = "omni-" + tool;
  const fs::path beside = fs::path(exe).parent_path() / name;
  const fs::path installed = fs::path(InstallPrefixOf(exe)) / OMNI_INSTALL_TOOL_SUBDIR / name;
  // Where /proc/self/exe cannot be read (a bare chroot) `exe` is argv[0]: the package's folder then.
  const fs::path package = fs::path("/usr") / OMNI_INSTALL_TOOL_SUBDIR / name;
  for (const fs::path& p : {beside, installed, package})
    if (::access(p.c_str(), X_OK) == 0) return p.string();
  return NotFoundError("the tool " + name + " is not installed (looked for " + beside.string() + ", " + installed.string() +
                       " and " + package.string() + ")");
}

std::vector<std::string> DataDirs() {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("OMNIKIT_DATA_DIR"); env != nullptr && *env != '\0') candidates.emplace_back(env);
  const std::string exe = ExecutablePath();
  if (!exe.empty()) candidates.push_back((fs::path(InstallPrefixOf(exe)) / OMNI_INSTALL_DATA_SUBDIR).string());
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
