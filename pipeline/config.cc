#include "config.h"

#include "util/options_io.h"

namespace reefmesh {

Status Config::Check() const { return enhance.Check().WithPrefix("enhance."); }

Config LoadConfig(const std::string& config_path, const std::vector<std::string>& overrides) {
  YAML::Node root(YAML::NodeType::Map);
  if (!config_path.empty()) {
    root = LoadYamlFile(config_path);
    if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  }
  for (const std::string& assignment : overrides) ApplyOverride(root, assignment);
  Config config;
  try {
    ReadOptions(root, "", config);
  } catch (const InputError& e) {
    throw InputError((config_path.empty() ? "" : config_path + ": ") + e.what());
  }
  const Status status = config.Check();
  if (!status.ok()) {
    throw InputError((config_path.empty() ? "" : config_path + ": ") + status.message());
  }
  return config;
}

nlohmann::json ConfigToJson(const Config& config) { return OptionsToJson(config); }

}  // namespace reefmesh
