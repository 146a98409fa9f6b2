#pragma once
// The files OmniKit ships (the reference rig and its configs under hw/) are found from where the
// executable is, never from the working folder, so every command works from any folder:
//   $OMNIKIT_DATA_DIR                      when set (a user's own copy),
//   <prefix>/share/omnikit                 beside an installed <prefix>/bin/omni (relocatable:
//                                          /usr, /opt/omnikit, or a dpkg --root folder),
//   /usr/share/omnikit                     where /proc/self/exe cannot be read (a bare chroot),
//   the source tree                        when run from a build folder.
#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni {

// The running executable (/proc/self/exe); empty where it cannot be read.
std::string ExecutablePath();

// The prefix an executable is installed under: <prefix>/bin/omni and the tools in
// <prefix>/libexec/omnikit/omni-<tool> both give <prefix>.
std::string InstallPrefixOf(const std::string& exe);

// The `omni` command a user runs: the front sets $OMNIKIT_OMNI to itself before it executes a tool,
// so a tool that runs other commands (omni batch) runs them through it; a tool started by hand
// finds the front beside it or in <prefix>/bin; else this executable.
std::string OmniCommandPath();

// The executable omni-<tool> that runs a command (apps/src/command_table.h): beside `exe` (a build
// folder), else in <prefix>/libexec/omnikit (/usr/libexec/omnikit where `exe` is only argv[0]).
// NotFound naming the places looked.
Result<std::string> FindTool(const std::string& exe, const std::string& tool);

// The folders searched for shipped files, in order; only those that exist.
std::vector<std::string> DataDirs();

// A path as the user gave it when it is absolute or names an existing file relative to the working
// folder; otherwise the first data folder's file of that relative name ("hw/omninxt/imu.yaml" ->
// /usr/share/omnikit/hw/omninxt/imu.yaml). NotFound, naming every place looked, when none has it.
Result<std::string> ResolveDataFile(const std::string& path);

// The version of this build (the CMake project's, "0.1.0").
std::string OmniKitVersion();

}  // namespace omni
