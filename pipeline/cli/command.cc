#include "cli/command.h"

#include "util/status.h"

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

std::string ParseTilesFlag(const std::string& text) {
  const size_t x = text.find_first_of("xX");
  try {
    if (x != std::string::npos) {
      size_t used_r = 0, used_c = 0;
      const int r = std::stoi(text.substr(0, x), &used_r);
      const int c = std::stoi(text.substr(x + 1), &used_c);
      if (used_r == x && used_c == text.size() - x - 1) {
        return "[" + std::to_string(r) + ", " + std::to_string(c) + "]";
      }
    }
  } catch (const std::exception&) {
  }
  throw InputError("--tiles " + text + ": expected ROWSxCOLS, e.g. 8x8 (MATLAB NumTiles order)");
}

}  // namespace reefmesh
