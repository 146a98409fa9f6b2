#pragma once
// Every top-level `omni` command: its name, the tool executable that runs it and its one-line
// summary. `omni` itself (front.cc) only reads this table and executes the tool, so that
// `omni --help` loads no heavy library; each tool links only the modules its commands need
// (apps/CMakeLists.txt), and its Register*Commands take their summaries from here.
#include <string_view>

namespace omni::apps {

struct CommandEntry {
  std::string_view name;
  std::string_view tool;  // omni-<tool>, beside `omni` in a build, in <prefix>/libexec/omnikit installed.
  std::string_view summary;
  // Subcommands (space-separated) that a lighter tool runs too, without the libraries of the rest:
  // `omni eval ate` loads no PCL, which only `omni eval cloud` needs (0.08 s of loading).
  std::string_view light_subcommands = {};
  std::string_view light_tool = {};
};

inline constexpr CommandEntry kCommands[] = {
    {"calib", "calib", "Calibrate a rig from a recording of a target (intrinsics, extrinsics, cameras to IMU); inspect and extract calibrations",
     "show extract", "calib-files"},
    {"camera", "camera", "Project and unproject through a rig's camera models"},
    {"info", "log",
     "Summarize a log: topics (schema, count, rate), time span, chunks and compression, frame-set integrity, IMU "
     "gaps, CRC status and any problems"},
    {"recover", "log", "Rebuild a valid, indexed log from a damaged one (cut off, bad CRCs) and say what was saved and what was lost"},
    {"import", "convert", "Convert datasets into OmniKit logs"},
    {"export", "convert", "Convert OmniKit logs to other formats"},
    {"eval", "eval", "Accuracy against ground truth (evo's definitions)", "ate rpe table", "eval-trajectory"},
    {"sim", "sim", "Simulate a flight of the rig: rendered fisheye images, IMU, motion capture, ground truth"},
    {"depth", "depth", "Omni-Depth: dense depth from the virtual stereo pairs of a log, world cloud and OctoMap"},
    {"vio", "vio", "Omni-VINS: visual-inertial odometry over the rig's cameras, in batch over a log"},
    {"batch", "batch", "Parameter sweeps over many logs, on this machine or a Slurm cluster"},
    {"record", "record", "Record the rig: four triggered cameras and the IMU into one log, with a status line each second"},
    {"devices", "record", "List what the recorder can use: V4L2 cameras with their formats, GPIO chips and lines, serial ports"},
    {"live", "live",
     "Run Omni-VINS and Omni-Depth live: stages on threads, ODOMETRY to the flight controller, a status line each "
     "second"},
    {"view", "view", "Serve a log over the Foxglove WebSocket protocol (play, pause, seek at a chosen rate) and name the shipped layout"},
};

// Every exit code of every command (`omni --help` prints them; docs/reference/exit-codes.md is
// generated from them).
struct ExitCodeEntry {
  int code;
  std::string_view meaning;
};
inline constexpr int kExitOk = 0, kExitError = 1, kExitProblems = 2, kExitLosses = 3, kExitUsage = 64, kExitInterrupted = 130;
inline constexpr ExitCodeEntry kExitCodes[] = {
    {kExitOk, "done: every output written"},
    {kExitError, "failed: the message names the file, key or value and what to do; no output is left half-written"},
    {kExitProblems,
     "done, with problems: omni info found problems in the file (listed); omni record / omni live stopped early (disk, "
     "device or write failure: the log is valid and complete up to there); omni calib compare found a difference beyond a "
     "--fail-* threshold (named)"},
    {kExitLosses, "omni recover: the log was rebuilt, but some of it was lost (listed: bytes and time ranges)"},
    {kExitUsage, "usage: an unknown command or flag, a missing or malformed value (the message names it; --help lists the flags)"},
    {kExitInterrupted,
     "omni batch: stopped by Ctrl-C or SIGTERM before it finished (rerun the same command to resume); omni record and omni live stop "
     "cleanly on them and exit 0"},
};

inline constexpr std::string_view kOmniDescription = "OmniKit: tools for omnidirectional aerial robots (four fisheye cameras + IMU)";

// The tool that runs `command` with `subcommand` (the word after it, or empty).
constexpr std::string_view ToolFor(const CommandEntry& command, std::string_view subcommand) {
  if (subcommand.empty() || command.light_tool.empty()) return command.tool;
  for (std::string_view rest = command.light_subcommands; !rest.empty();) {
    const size_t space = rest.find(' ');
    if (rest.substr(0, space) == subcommand) return command.light_tool;
    rest = space == std::string_view::npos ? std::string_view() : rest.substr(space + 1);
  }
  return command.tool;
}

// The summary of a command in kCommands (empty for a name that is not there).
constexpr std::string_view CommandSummary(std::string_view name) {
  for (const CommandEntry& c : kCommands)
    if (c.name == name) return c.summary;
  return {};
}

}  // namespace omni::apps
