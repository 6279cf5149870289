#include "config.h"

#include "util/options_io.h"

namespace reefmesh {

YAML::Node LoadConfigTree(const std::string& config_path, const std::vector<std::string>& overrides) {
  YAML::Node root(YAML::NodeType::Map);
  if (!config_path.empty()) {
    root = LoadYamlFile(config_path);
    if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  }
  for (const std::string& assignment : overrides) ApplyOverride(root, assignment);
  return root;
}

Status Config::Check() const {
  const std::pair<const char*, Status> checks[] = {
      {"", pair.Check()},          {"video.", video.Check()},     {"sync.", sync.Check()},
      {"select.", select.Check()}, {"run.", run.Check()},         {"dense.", dense.Check()},
      {"map.", map.Check()},       {"metrics.", metrics.Check()}, {"preview.", preview.Check()},
      {"merge.", merge.Check()},
  };
  for (const auto& [prefix, status] : checks) {
    if (!status.ok()) return status.WithPrefix(prefix);
  }
  return Status::Ok();
}

nlohmann::json ConfigToJson(const Config& config) { return OptionsToJson(config); }

}  // namespace reefmesh
