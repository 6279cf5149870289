// reefmesh: the command-line entry point. Thin: each subcommand registers its flags (cli/*_cli.cc)
// and calls a command in pipeline/. Exit codes: 0 success; 2 for anything the user can fix
// (usage, config, missing or invalid input); 1 for a failure while processing.

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "cli/command.h"
#include "reefmesh/version.h"
#include "util/status.h"

namespace reefmesh {
namespace {

constexpr int kExitOk = 0;
constexpr int kExitProcessing = 1;
constexpr int kExitUser = 2;

int Main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_mt("reefmesh"));
  spdlog::set_pattern("[%H:%M:%S] %^%l%$ %v");

  CLI::App app{"reefmesh: 3D seafloor meshes from underwater stereo dive videos"};
  app.set_version_flag("--version", std::string("reefmesh ") + kVersion);
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Log debug messages");

  // One line per subcommand.
  std::vector<Command> commands;
  commands.push_back(RegisterEnhanceCommand(app));
  commands.push_back(RegisterSynthCommand(app));
  commands.push_back(RegisterEvalCommand(app));
  commands.push_back(RegisterPairCommand(app));
  commands.push_back(RegisterRunCommand(app));
  commands.push_back(RegisterExtractCommand(app));
  commands.push_back(RegisterConfigCommand(app));
  commands.push_back(RegisterCalibrateCommand(app));
  commands.push_back(RegisterStudyCommand(app));
  commands.push_back(RegisterBatchCommand(app));
  commands.push_back(RegisterMergeCommand(app));

  // CLI11 answers an unknown command with "A subcommand is required": name it instead.
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    std::string names;
    for (const Command& command : commands) {
      known = known || command.app->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + command.app->get_name();
    }
    if (!known) {
      spdlog::error("unknown command '{}' (commands: {}); see reefmesh --help", argv[1], names);
      return kExitUser;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUser;
  }
  if (verbose) spdlog::set_level(spdlog::level::debug);

  try {
    for (const Command& command : commands) {
      if (command.app->parsed()) command.run();
    }
  } catch (const InputError& e) {
    spdlog::error("{}", e.what());
    return kExitUser;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return kExitProcessing;
  }
  return kExitOk;
}

}  // namespace
}  // namespace reefmesh

int main(int argc, char** argv) { return reefmesh::Main(argc, argv); }
