#pragma once
// The whole configuration: one section per stage, each mapping one to one onto that stage's
// Options struct. config/default.yaml documents every key with its default.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "enhance/enhance.h"
#include "util/status.h"

namespace reefmesh {

struct Config {
  // Contrast enhancement before feature detection.
  EnhanceOptions enhance;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enhance", enhance);
  }
};

// Defaults, then `config_path` (if not empty), then each "key=value" of `overrides` in order.
// Throws InputError naming the file, key and value for a missing file, bad YAML, an unknown key,
// a value of the wrong type or one that fails a stage's Check().
Config LoadConfig(const std::string& config_path, const std::vector<std::string>& overrides);

// The effective configuration as JSON (for stats.json and run.json).
nlohmann::json ConfigToJson(const Config& config);

}  // namespace reefmesh
