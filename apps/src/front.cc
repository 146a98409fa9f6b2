// `omni`: the command a user types. It finds the command's name in its arguments, and executes
// the tool that runs it (omni-<tool>, apps/src/command_table.h) with the same arguments, so that
// `omni --help` and every command start without loading the libraries of the others (PCL, Ceres,
// OctoMap, OpenCV): the front links none of them.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "command_table.h"
#include "malloc_tunables.h"
#include "omni/core/data_files.h"

namespace {

using omni::apps::kCommands;

void PrintHelp(std::FILE* out, const char* argv0) {
  std::fprintf(out, "%.*s\nUsage: %s [OPTIONS] SUBCOMMAND\n\n", static_cast<int>(omni::apps::kOmniDescription.size()), omni::apps::kOmniDescription.data(),
               argv0);
  std::fprintf(out, "Options:\n  %-28s%s\n  %-28s%s\n  %-28s%s\n\nSubcommands:\n", "-h,--help", "Print this help message and exit", "--log-level TEXT=info",
               "debug, info, warning, error or off", "--version", "Display program version information and exit");
  for (const auto& c : kCommands)
    std::fprintf(out, "  %-28.*s%.*s\n", static_cast<int>(c.name.size()), c.name.data(), static_cast<int>(c.summary.size()), c.summary.data());
  std::fprintf(out, "\n'%s SUBCOMMAND --help' describes a subcommand.\n\nExit codes (every command):\n", argv0);
  for (const auto& e : omni::apps::kExitCodes) std::fprintf(out, "  %-4d%.*s\n", e.code, static_cast<int>(e.meaning.size()), e.meaning.data());
}

}  // namespace

int main(int argc, char** argv) {
  constexpr int kUsageError = omni::apps::kExitUsage;  // As the tools' for their own flags.
  const std::string_view log_level_flag = "--log-level";
  int i = 1;
  for (; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a == "-h" || a == "--help") {
      PrintHelp(stdout, argv[0]);
      return 0;
    }
    if (a == "--version") {
      std::printf("omni %s\n", omni::OmniKitVersion().c_str());
      return 0;
    }
    if (a == log_level_flag) {
      ++i;  // Its value; the tool checks it.
      continue;
    }
    if (a.substr(0, log_level_flag.size() + 1) == "--log-level=") continue;
    break;
  }
  if (i >= argc) {
    std::fprintf(stderr, "A subcommand is required\nRun with --help for more information.\n");
    return kUsageError;
  }
  const std::string_view name = argv[i];
  const omni::apps::CommandEntry* command = nullptr;
  for (const auto& c : kCommands)
    if (c.name == name) command = &c;
  if (command == nullptr) {
    std::fprintf(stderr, "%s: '%s' is not a subcommand of omni (%s --help lists them)\n", argv[0], argv[i], argv[0]);
    return kUsageError;
  }
  const std::string self = omni::ExecutablePath();
  const std::string_view tool_name = omni::apps::ToolFor(*command, i + 1 < argc ? argv[i + 1] : "");
  omni::Result<std::string> tool = omni::FindTool(self.empty() ? std::string(argv[0]) : self, std::string(tool_name));
  if (!tool.ok()) {
    std::fprintf(stderr, "%s: cannot run '%s': %s\n", argv[0], argv[i], tool.status().message().c_str());
    return 1;
  }
  // A tool that runs other commands (omni batch) runs them through this front.
  if (!self.empty()) ::setenv("OMNIKIT_OMNI", self.c_str(), 1);
  ::setenv("GLIBC_TUNABLES", omni::apps::ToolMallocTunables(std::getenv("GLIBC_TUNABLES")).c_str(), 1);
  std::vector<char*> args(argv, argv + argc);
  args.push_back(nullptr);
  ::execv(tool->c_str(), args.data());  // argv[0] kept: the tool's usage lines say `omni ...`.
  std::fprintf(stderr, "%s: cannot run %s: %s\n", argv[0], tool->c_str(), std::strerror(errno));
  return 1;
}
