#include "cli/command.h"

namespace reefmesh {

void ConfigFlags::Add(CLI::App* cmd) {
  cmd->add_option("--config", config_path, "YAML configuration (see config/default.yaml)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--set", overrides,
                  "Override one option, key=value (repeatable), e.g. --set enhance.clahe.alpha=0.5")
      ->take_all();
}

void AddFlagOverride(const CLI::App* cmd, const char* flag, const std::string& key,
                     const std::string& value, std::vector<std::string>& sets) {
  if (cmd->count(flag) > 0) sets.push_back(key + "=" + value);
}

}  // namespace reefmesh
