// Subcommands of the `lessmap` tool. Each lives in its own cmd_<name>.cc and registers its
// CLI11 subcommand; the callback runs when it is selected. Add a subcommand by writing a
// Register<Name>Command function here and calling it from lessmap_main.cc.
#pragma once

#include <CLI/CLI.hpp>

namespace lessmap::tools {

// Registers `extract`.
void RegisterExtractCommand(CLI::App& app);
// Registers `eval` (with `eval frontend`; `eval traj` and others attach to the same parent).
CLI::App* RegisterEvalCommand(CLI::App& app);

// Registers `map` (cmd_map.cc).
void RegisterMapCommand(CLI::App& app);
// Attaches `eval traj` and `eval map` to the `eval` parent (cmd_eval_mapping.cc).
void RegisterEvalMappingCommands(CLI::App* eval);

void RegisterLocalizationCommands(CLI::App& app);  // `gtmap` and `localize` (cmd_localize.cc)

// Registers `calib` and attaches `eval calib` to the `eval` parent (cmd_calib.cc).
void RegisterCalibCommands(CLI::App& app, CLI::App* eval);

// Exit code a subcommand callback reports through CLI::RuntimeError.
inline constexpr int kExitFailure = 1;

}  // namespace lessmap::tools
