#include "config.h"

#include <filesystem>
#include <fstream>
#include <functional>
#include <set>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "util/options_io.h"

namespace reefmesh {
namespace {

const std::string kDefaultYaml = std::string(REEFMESH_TEST_DATA_DIR) + "/../../config/default.yaml";

std::string WriteTemp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("reefmesh_config_test_" + name);
  std::ofstream(path) << text;
  return path.string();
}

void CollectLeafKeys(const YAML::Node& node, const std::string& prefix, std::set<std::string>& out) {
  for (const auto& kv : node) {
    const std::string key = prefix.empty() ? kv.first.as<std::string>() : prefix + "." + kv.first.as<std::string>();
    if (kv.second.IsMap()) {
      CollectLeafKeys(kv.second, key, out);
    } else {
      out.insert(key);
    }
  }
}

TEST(ConfigTest, DefaultYamlListsEveryOptionWithItsDefault) {
  const Config from_file = LoadConfig(kDefaultYaml, {});
  EXPECT_EQ(ConfigToJson(from_file), ConfigToJson(Config{}));
  std::set<std::string> yaml_keys;
  CollectLeafKeys(YAML::LoadFile(kDefaultYaml), "", yaml_keys);
  const auto struct_keys = OptionKeys(Config{});
  EXPECT_EQ(yaml_keys, std::set<std::string>(struct_keys.begin(), struct_keys.end()));
}

TEST(ConfigTest, SetOverridesFileAndFileOverridesDefaults) {
  const std::string path = WriteTemp("a.yaml", "enhance:\n  clahe:\n    alpha: 0.7\n    nbins: 128\n");
  const Config c = LoadConfig(path, {"enhance.clahe.nbins=64", "enhance.method=he",
                                     "enhance.clahe.num_tiles=[4, 6]"});
  EXPECT_DOUBLE_EQ(c.pair.enhance.clahe.alpha, 0.7);
  EXPECT_EQ(c.pair.enhance.clahe.nbins, 64);
  EXPECT_EQ(c.pair.enhance.method, EnhanceMethod::kHistEq);
  EXPECT_EQ(c.pair.enhance.clahe.num_tiles[0], 4);
  EXPECT_EQ(c.pair.enhance.clahe.num_tiles[1], 6);
  EXPECT_DOUBLE_EQ(c.pair.enhance.clahe.clip_limit, 0.01);
}

void ExpectInputError(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    FAIL() << "no error, expected one mentioning " << needle;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(ConfigTest, ErrorsNameTheKeyAndValue) {
  ExpectInputError([] { LoadConfig("", {"enhance.clahe.alpah=0.5"}); }, "enhance.clahe.alpah");
  ExpectInputError([] { LoadConfig("", {"enhanse.method=he"}); }, "enhanse");
  ExpectInputError([] { LoadConfig("", {"enhance.clahe.clip_limit=1.5"}); }, "enhance.clahe.clip_limit = 1.5");
  ExpectInputError([] { LoadConfig("", {"enhance.clahe.alpha=abc"}); }, "enhance.clahe.alpha = abc");
  ExpectInputError([] { LoadConfig("", {"enhance.method=sharpen"}); }, "none|he|stretch|clahe");
  ExpectInputError([] { LoadConfig("", {"enhance.clahe.num_tiles=[8]"}); }, "enhance.clahe.num_tiles");
  ExpectInputError([] { LoadConfig("", {"enhance.clahe.nbins"}); }, "key=value");
  ExpectInputError([] { LoadConfig("/nonexistent/reefmesh.yaml", {}); }, "/nonexistent/reefmesh.yaml");
  const std::string bad = WriteTemp("bad.yaml", "enhance: [unclosed\n");
  ExpectInputError([&] { LoadConfig(bad, {}); }, bad);
  const std::string unknown = WriteTemp("unknown.yaml", "enhance:\n  clahe:\n    tiles: [8, 8]\n");
  ExpectInputError([&] { LoadConfig(unknown, {}); }, "enhance.clahe.tiles");
}

}  // namespace
}  // namespace reefmesh
