// omni info LOG [--json]; omni recover IN --out OUT
#include <iostream>

#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/formats/log_tools.h"
#include "omni/formats/rosbag.h"
#include "omni/formats/topics.h"

namespace omni::apps {

void RegisterLogCommands(CLI::App& app, int* exit_code) {
  auto info_path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto check = std::make_shared<bool>(false);
  CLI::App* info = app.add_subcommand("info", std::string(CommandSummary("info")));
  info->add_option("LOG", *info_path, "MCAP log, a ROS 1 bag (.bag), or a ROS 2 bag (folder with metadata.yaml, or its .db3)");
  auto topics_reference = std::make_shared<bool>(false);
  info->add_flag("--topics-reference", *topics_reference, "print the table of every topic OmniKit's logs carry (Markdown) and exit")->group("");
  info->add_flag("--json", *json, "print the summary as JSON");
  info->add_flag("--check", *check,
                 "read every byte: validate every CRC, and count frame sets and IMU gaps from the messages' own "
                 "stamps (without it: from the summary and indexes, in milliseconds for any size)");
  info->callback([=] {
    if (*topics_reference) {
      std::cout << formats::TopicsMarkdown();
      return;
    }
    if (info_path->empty()) {
      LogError("omni info: no LOG given (see --help)");
      *exit_code = kExitUsage;
      return;
    }
    if (formats::IsBag(*info_path)) {  // As rosbag info: from the bag's index (or a scan without one).
      Result<std::unique_ptr<formats::BagReader>> bag = formats::OpenBag(*info_path);
      if (!bag.ok()) {
        LogError("{}", bag.status().message());
        *exit_code = 1;
        return;
      }
      std::cout << (*json ? (*bag)->info().ToJson() : (*bag)->info().Summary());
      *exit_code = (*bag)->info().indexed && (*bag)->info().bytes_lost == 0 ? 0 : 2;
      return;
    }
    Result<formats::LogInfo> r = formats::InspectLog(*info_path, formats::InspectOptions{*check});
    if (!r.ok()) {
      LogError("{}", r.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << (*json ? r->ToJson() : r->ToText());
    *exit_code = r->problems.empty() ? 0 : 2;
    if (!r->problems.empty() && !*json) {
      LogWarning("{}: a damaged log is refused by omni vio, depth and live --replay: `omni recover {} --out REPAIRED.mcap` rebuilds it from what can be read",
                 *info_path, *info_path);
    }
  });
  info->footer("Exit code: 0 clean, 2 the file has problems (listed), 1 it could not be read.");

  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  CLI::App* recover = app.add_subcommand("recover", std::string(CommandSummary("recover")));
  recover->add_option("IN", *in, "damaged MCAP file")->required();
  recover->add_option("--out", *out, "recovered MCAP file")->required();
  auto compression = std::make_shared<std::string>();
  recover->add_option("--compression", *compression, "chunk compression of OUT: zstd, lz4 or none (default: the input's)");
  recover->footer("Exit code: 0 nothing lost, 3 recovered with losses (listed), 1 failure.");
  recover->callback([=] {
    formats::McapWriterOptions wo;
    if (!compression->empty()) {
      Result<formats::Compression> c = formats::CompressionFromString(*compression);
      if (!c.ok()) {
        LogError("--compression: {}", c.status().message());
        *exit_code = 1;
        return;
      }
      wo.compression = *c;
    }
    Result<formats::RecoverSummary> r = formats::RecoverLog(*in, *out, wo, compression->empty());
    if (!r.ok()) {
      LogError("{}", r.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << r->ToText();
    for (const auto& p : r->problems) LogWarning("{}", p);
    *exit_code = r->anything_lost() ? 3 : 0;
  });
}

}  // namespace omni::apps
