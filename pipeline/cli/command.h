#pragma once
// How a subcommand plugs into the CLI: each command file defines one Register function that adds
// its CLI11 subcommand and returns the action to run when it was chosen. main.cc lists them.

#include <CLI/CLI.hpp>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace reefmesh {

// Flags shared by every command that reads the configuration.
struct ConfigFlags {
  std::string config_path;             // --config FILE
  std::vector<std::string> overrides;  // --set key=value, in order

  void Add(CLI::App* cmd);
};

// A registered subcommand: its CLI11 app and the action that runs it (throws InputError for
// user-fixable problems, anything else for processing failures).
struct Command {
  CLI::App* app = nullptr;
  std::function<void()> run;
};

// Appends "key=value" to `sets` when `flag` was given on the command line: explicit flags override
// --config and --set.
void AddFlagOverride(const CLI::App* cmd, const char* flag, const std::string& key,
                     const std::string& value, std::vector<std::string>& sets);

// Converts a --tiles value "RxC" (MATLAB NumTiles order: rows first) into a YAML list "[R, C]";
// InputError otherwise.
std::string ParseTilesFlag(const std::string& text);

Command RegisterEnhanceCommand(CLI::App& app);
Command RegisterSynthCommand(CLI::App& app);
Command RegisterEvalCommand(CLI::App& app);
Command RegisterPairCommand(CLI::App& app);
Command RegisterConfigCommand(CLI::App& app);
Command RegisterRunCommand(CLI::App& app);
Command RegisterExtractCommand(CLI::App& app);
Command RegisterCalibrateCommand(CLI::App& app);
Command RegisterStudyCommand(CLI::App& app);
Command RegisterBatchCommand(CLI::App& app);
Command RegisterMergeCommand(CLI::App& app);

}  // namespace reefmesh
