#pragma once
// Subcommand registration for the `omni` executable. Each Register* adds its subcommands to the
// app; when one runs, it stores its exit code in *exit_code (0 ok, 1 error).

#include <CLI/CLI.hpp>

namespace omni::apps {

void RegisterCalibCommands(CLI::App& app, int* exit_code);
void RegisterCameraCommands(CLI::App& app, int* exit_code);
void RegisterLogCommands(CLI::App& app, int* exit_code);
void RegisterConvertCommands(CLI::App& app, int* exit_code);
void RegisterEvalCommands(CLI::App& app, int* exit_code);
void RegisterSimCommands(CLI::App& app, int* exit_code);
void RegisterDepthCommands(CLI::App& app, int* exit_code);
void RegisterVioCommands(CLI::App& app, int* exit_code);
void RegisterBatchCommands(CLI::App& app, int* exit_code);
void RegisterRecordCommands(CLI::App& app, int* exit_code);
void RegisterLiveCommands(CLI::App& app, int* exit_code);
void RegisterViewCommands(CLI::App& app, int* exit_code);

}  // namespace omni::apps
