#pragma once
// Maps Options structs onto YAML (config files, --set) and JSON (stats, run records).
//
// Every Options struct lists its fields once, in a member template
//   template <typename V> void Visit(V& v) { v("alpha", alpha); v("clahe", clahe); ... }
// Field types: bool, int, int64_t, double, std::string, named enums (util/enum.h),
// std::array<int, N>, std::vector<double>, std::vector<std::string> and nested Options (anything with Visit). The readers
// and writers below are the only code that knows about YAML or JSON.

#include <array>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

template <typename T, typename V>
concept VisitableWith = requires(T& t, V& v) { t.Visit(v); };

// Reads a YAML mapping into an Options struct. Keys absent from the mapping keep their
// defaults; a key the struct does not have, or a value of the wrong type, is an InputError
// that names the full key path ("enhance.clahe.alpha").
class YamlOptionsReader {
 public:
  // `path` is the dotted key path of `node` ("" for the root).
  YamlOptionsReader(YAML::Node node, std::string path) : node_(std::move(node)), path_(std::move(path)) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) {
      throw InputError(DisplayPath() + ": expected a mapping of options");
    }
  }

  template <typename T>
  void operator()(const char* key, T& value) {
    seen_.insert(key);
    if (!node_ || node_.IsNull()) return;
    YAML::Node child = node_[key];
    if (!child) return;
    const std::string child_path = Join(key);
    if constexpr (VisitableWith<T, YamlOptionsReader>) {
      YamlOptionsReader nested(child, child_path);
      value.Visit(nested);
      nested.RejectUnknownKeys();
    } else {
      ReadValue(child, child_path, value);
    }
  }

  // Throws InputError naming every key of the mapping that no field claimed.
  void RejectUnknownKeys() const {
    if (!node_ || !node_.IsMap()) return;
    std::string unknown;
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (!seen_.count(key)) unknown += (unknown.empty() ? "" : ", ") + Join(key.c_str());
    }
    if (!unknown.empty()) {
      std::string allowed;
      for (const auto& k : seen_) allowed += (allowed.empty() ? "" : ", ") + k;
      throw InputError("unknown configuration key " + unknown + " (known keys here: " + allowed + ")");
    }
  }

 private:
  std::string Join(const char* key) const { return path_.empty() ? key : path_ + "." + key; }
  std::string DisplayPath() const { return path_.empty() ? "<config root>" : path_; }

  static std::string Text(const YAML::Node& n) {
    if (n.IsScalar()) return n.Scalar();
    YAML::Emitter e;
    e << YAML::Flow << n;
    return e.c_str();
  }

  template <typename T>
  static void ReadScalar(const YAML::Node& n, const std::string& path, T& value, const char* what) {
    if (!n.IsScalar()) throw InputError(path + " = " + Text(n) + ": expected " + what);
    try {
      value = n.as<T>();
    } catch (const YAML::Exception&) {
      throw InputError(path + " = " + Text(n) + ": expected " + what);
    }
  }

  static void ReadValue(const YAML::Node& n, const std::string& path, bool& v) {
    ReadScalar(n, path, v, "true or false");
  }
  static void ReadValue(const YAML::Node& n, const std::string& path, int& v) {
    ReadScalar(n, path, v, "an integer");
  }
  static void ReadValue(const YAML::Node& n, const std::string& path, int64_t& v) {
    ReadScalar(n, path, v, "an integer");
  }
  static void ReadValue(const YAML::Node& n, const std::string& path, double& v) {
    ReadScalar(n, path, v, "a number");
  }
  static void ReadValue(const YAML::Node& n, const std::string& path, std::string& v) {
    ReadScalar(n, path, v, "a string");
  }
  template <NamedEnum E>
  static void ReadValue(const YAML::Node& n, const std::string& path, E& v) {
    std::string name;
    ReadScalar(n, path, name, ("one of " + EnumAllowed<E>()).c_str());
    auto parsed = EnumFromString<E>(name);
    if (!parsed) throw InputError(path + " = " + name + ": expected one of " + EnumAllowed<E>());
    v = *parsed;
  }
  template <size_t N>
  static void ReadValue(const YAML::Node& n, const std::string& path, std::array<int, N>& v) {
    if (!n.IsSequence() || n.size() != N) {
      throw InputError(path + " = " + Text(n) + ": expected a list of " + std::to_string(N) +
                       " integers");
    }
    for (size_t i = 0; i < N; ++i) ReadScalar(n[i], path, v[i], "an integer");
  }
  static void ReadValue(const YAML::Node& n, const std::string& path, std::vector<double>& v) {
    if (!n.IsSequence()) throw InputError(path + " = " + Text(n) + ": expected a list of numbers");
    v.clear();
    for (const auto& e : n) {
      double x = 0;
      ReadScalar(e, path, x, "a number");
      v.push_back(x);
    }
  }
  static void ReadValue(const YAML::Node& n, const std::string& path,
                        std::vector<std::string>& v) {
    if (!n.IsSequence()) throw InputError(path + " = " + Text(n) + ": expected a list of strings");
    v.clear();
    for (const auto& e : n) {
      std::string x;
      ReadScalar(e, path, x, "a string");
      v.push_back(x);
    }
  }

  YAML::Node node_;
  std::string path_;
  std::set<std::string> seen_;
};

// Writes an Options struct as a JSON object (enums by name).
class JsonOptionsWriter {
 public:
  template <typename T>
  void operator()(const char* key, T& value) {
    if constexpr (VisitableWith<T, JsonOptionsWriter>) {
      JsonOptionsWriter nested;
      value.Visit(nested);
      json_[key] = nested.json_;
    } else if constexpr (NamedEnum<T>) {
      json_[key] = EnumToString(value);
    } else {
      json_[key] = value;
    }
  }
  const nlohmann::json& json() const { return json_; }

 private:
  nlohmann::json json_ = nlohmann::json::object();
};

// Lists every key path of an Options struct ("enhance.clahe.alpha"), for --help and tests.
class KeyLister {
 public:
  explicit KeyLister(std::string prefix = "") : prefix_(std::move(prefix)) {}
  template <typename T>
  void operator()(const char* key, T& value) {
    const std::string path = prefix_.empty() ? key : prefix_ + "." + key;
    if constexpr (VisitableWith<T, KeyLister>) {
      KeyLister nested(path);
      value.Visit(nested);
      keys_.insert(keys_.end(), nested.keys_.begin(), nested.keys_.end());
    } else {
      keys_.push_back(path);
    }
  }
  const std::vector<std::string>& keys() const { return keys_; }

 private:
  std::string prefix_;
  std::vector<std::string> keys_;
};

template <typename T>
void ReadOptions(const YAML::Node& node, const std::string& path, T& options) {
  YamlOptionsReader reader(node, path);
  options.Visit(reader);
  reader.RejectUnknownKeys();
}

template <typename T>
nlohmann::json OptionsToJson(T options) {
  JsonOptionsWriter writer;
  options.Visit(writer);
  return writer.json();
}

template <typename T>
std::vector<std::string> OptionKeys(T options) {
  KeyLister lister;
  options.Visit(lister);
  return lister.keys();
}

// Applies one "a.b.c=value" override to a YAML tree, creating mappings on the way. The value is
// parsed as YAML ("0.02", "[4, 6]", "rayleigh"). Throws InputError on a malformed override.
void ApplyOverride(YAML::Node& root, const std::string& assignment);

// Loads a YAML file (InputError naming the file if it is missing or malformed).
YAML::Node LoadYamlFile(const std::string& path);

}  // namespace reefmesh
