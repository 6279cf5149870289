// `reefmesh config`: prints the effective configuration (defaults, then --config, then --set).
#include <iostream>

#include <yaml-cpp/yaml.h>

#include "cli/command.h"
#include "config.h"

namespace reefmesh {
namespace {

void EmitJson(YAML::Emitter& out, const nlohmann::json& j) {
  if (j.is_object()) {
    out << YAML::BeginMap;
    for (const auto& [key, value] : j.items()) {
      out << YAML::Key << key << YAML::Value;
      EmitJson(out, value);
    }
    out << YAML::EndMap;
  } else if (j.is_array()) {
    out << YAML::Flow << YAML::BeginSeq;
    for (const auto& value : j) EmitJson(out, value);
    out << YAML::EndSeq;
  } else if (j.is_string()) {
    out << j.get<std::string>();
  } else if (j.is_boolean()) {
    out << j.get<bool>();
  } else if (j.is_number_integer()) {
    out << j.get<int64_t>();
  } else {
    out << j.get<double>();
  }
}

}  // namespace

std::string ConfigToYaml(const Config& config) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  EmitJson(out, ConfigToJson(config));
  return std::string(out.c_str()) + "\n";
}

Command RegisterConfigCommand(CLI::App& app) {
  auto flags = std::make_shared<ConfigFlags>();
  CLI::App* cmd = app.add_subcommand(
      "config",
      "Print the effective configuration as YAML: the defaults (config/default.yaml documents "
      "each key), then --config, then --set. Checks it as every command does.");
  flags->Add(cmd);
  return {cmd, [flags] {
            std::cout << ConfigToYaml(LoadConfig(flags->config_path, flags->overrides));
          }};
}

}  // namespace reefmesh
