// omni info LOG [--json]; omni recover IN --out OUT
#include <iostream>

#include "commands.h"
#include "omni/core/logging.h"
#include "omni/formats/log_tools.h"

namespace omni::apps {

void RegisterLogCommands(CLI::App& app, int* exit_code) {
  auto info_path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  CLI::App* info = app.add_subcommand(
      "info", "Summarize a log: topics (schema, count, rate), time span, chunks and compression, frame-set "
              "integrity, IMU gaps, CRC status and any problems");
  info->add_option("LOG", *info_path, "MCAP log")->required();
  info->add_flag("--json", *json, "print the summary as JSON");
  info->callback([=] {
    Result<formats::LogInfo> r = formats::InspectLog(*info_path);
    if (!r.ok()) {
      LogError("{}", r.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << (*json ? r->ToJson() : r->ToText());
    *exit_code = r->problems.empty() ? 0 : 2;
  });
  info->footer("Exit code: 0 clean, 2 the file has problems (listed), 1 it could not be read.");

  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  CLI::App* recover = app.add_subcommand(
      "recover", "Rebuild a valid, indexed log from a damaged one (cut off, bad CRCs) and say what was saved "
                 "and what was lost");
  recover->add_option("IN", *in, "damaged MCAP file")->required();
  recover->add_option("--out", *out, "recovered MCAP file")->required();
  recover->footer("Exit code: 0 nothing lost, 3 recovered with losses (listed), 1 failure.");
  recover->callback([=] {
    Result<formats::RecoverSummary> r = formats::RecoverLog(*in, *out);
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
