#include "util/options_io.h"

#include <filesystem>
#include <sstream>

namespace reefmesh {

void ApplyOverride(YAML::Node& root, const std::string& assignment) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw InputError("--set " + assignment + ": expected key=value, e.g. enhance.clahe.alpha=0.4");
  }
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string part; std::getline(ss, part, '.');) {
    if (part.empty()) throw InputError("--set " + assignment + ": empty component in key " + key);
    parts.push_back(part);
  }
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError("--set " + assignment + ": cannot parse value '" + text + "'");
  }
  if (!root || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  // yaml-cpp nodes are handles: walk with fresh handles, reset() never assigns through them.
  YAML::Node node;
  node.reset(root);
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    if (!node.IsMap()) throw InputError("--set " + key + ": " + parts[i - 1] + " is not a section");
    YAML::Node child = node[parts[i]];
    if (!child || child.IsNull()) {
      node[parts[i]] = YAML::Node(YAML::NodeType::Map);
      child = node[parts[i]];
    }
    node.reset(child);
  }
  if (!node.IsMap()) throw InputError("--set " + key + ": not inside a section of options");
  node[parts.back()] = value;
}

YAML::Node LoadYamlFile(const std::string& path) {
  if (!std::filesystem::exists(path)) throw InputError("config file not found: " + path);
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw InputError("config file " + path + " is not valid YAML: " + e.what());
  }
}

}  // namespace reefmesh
