#include "batch/manifest.h"

#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include "util/atomic_file.h"
#include "util/status.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

const char* const kTopKeys[] = {"version", "dives", "unmatched"};
const char* const kDiveKeys[] = {"name", "left",   "right", "calib",
                                 "gt",   "offset", "set",   "warnings"};
const char* const kUnmatchedKeys[] = {"path", "reason"};

template <size_t N>
std::string KeyList(const char* const (&keys)[N]) {
  std::string s;
  for (const char* k : keys) {
    if (!s.empty()) s += ", ";
    s += k;
  }
  return s;
}

template <size_t N>
void RejectUnknownKeys(const YAML::Node& node, const char* const (&keys)[N],
                       const std::string& where) {
  for (const auto& kv : node) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "<non-scalar key>";
    bool known = false;
    for (const char* k : keys) known = known || key == k;
    if (!known)
      throw InputError(where + ": unknown key '" + key + "' (known keys: " + KeyList(keys) + ")");
  }
}

fs::path Resolve(const std::string& text, const fs::path& base_dir) {
  const fs::path p(text);
  return (p.is_absolute() ? p : base_dir / p).lexically_normal();
}

std::string Scalar(const YAML::Node& node, const std::string& where, const char* key) {
  if (!node.IsScalar() || node.Scalar().empty()) {
    throw InputError(where + ": '" + key + "' must be a non-empty string");
  }
  return node.Scalar();
}

// A path list: one string (a single chapter) or a sequence of strings.
std::vector<fs::path> PathList(const YAML::Node& node, const std::string& where, const char* key,
                               const fs::path& base_dir) {
  std::vector<fs::path> paths;
  if (node && node.IsScalar() && !node.Scalar().empty()) {
    paths.push_back(Resolve(node.Scalar(), base_dir));
  } else if (node && node.IsSequence()) {
    for (const auto& item : node) paths.push_back(Resolve(Scalar(item, where, key), base_dir));
  }
  if (paths.empty()) {
    throw InputError(where + ": '" + key +
                     "' is missing or empty (a video file or a list of chapter files)");
  }
  return paths;
}

std::vector<std::string> StringList(const YAML::Node& node, const std::string& where,
                                    const char* key) {
  std::vector<std::string> out;
  if (!node || node.IsNull()) return out;
  if (node.IsScalar()) {
    out.push_back(node.Scalar());
    return out;
  }
  if (!node.IsSequence()) throw InputError(where + ": '" + key + "' must be a list of strings");
  for (const auto& item : node) {
    if (!item.IsScalar()) throw InputError(where + ": '" + key + "' must be a list of strings");
    out.push_back(item.Scalar());
  }
  return out;
}

DiveEntry ParseDive(const YAML::Node& node, size_t index, const fs::path& base_dir,
                    const std::string& source) {
  std::string where = source + ": dives[" + std::to_string(index) + "]";
  if (!node.IsMap()) throw InputError(where + ": expected a mapping with name, left, right, calib");
  DiveEntry d;
  if (!node["name"]) throw InputError(where + ": 'name' is missing");
  d.name = Scalar(node["name"], where, "name");
  where += " (" + d.name + ")";
  if (!IsValidDiveName(d.name)) {
    throw InputError(where + ": name '" + d.name +
                     "' is not a usable folder name (letters, digits, '.', '_', '-'; not starting "
                     "with '.'; at most " +
                     std::to_string(kMaxDiveNameLength) + " characters)");
  }
  RejectUnknownKeys(node, kDiveKeys, where);
  d.left = PathList(node["left"], where, "left", base_dir);
  d.right = PathList(node["right"], where, "right", base_dir);
  if (node["calib"] && !node["calib"].IsNull())
    d.calib = Resolve(Scalar(node["calib"], where, "calib"), base_dir);
  if (node["gt"] && !node["gt"].IsNull()) d.gt = Resolve(Scalar(node["gt"], where, "gt"), base_dir);
  if (node["offset"] && !node["offset"].IsNull()) {
    try {
      d.offset_frames = node["offset"].as<int>();
    } catch (const YAML::Exception&) {
      throw InputError(where + ": 'offset' must be an integer number of frames");
    }
  }
  d.overrides = StringList(node["set"], where, "set");
  for (const std::string& o : d.overrides) {
    const size_t eq = o.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw InputError(where + ": set entry '" + o + "' is not key=value");
    }
  }
  d.warnings = StringList(node["warnings"], where, "warnings");
  return d;
}

void EmitPathList(YAML::Emitter& out, const std::vector<fs::path>& paths,
                  const fs::path& base_dir) {
  out << YAML::BeginSeq;
  for (const fs::path& p : paths) out << RelativePathText(p, base_dir);
  out << YAML::EndSeq;
}

}  // namespace

bool IsValidDiveName(const std::string& name) {
  if (name.empty() || name.size() > kMaxDiveNameLength || name[0] == '.') return false;
  for (const unsigned char c : name) {
    if (!(std::isalnum(c) || c == '.' || c == '_' || c == '-')) return false;
  }
  return true;
}

std::string SanitizeDiveName(const std::string& text) {
  std::string s;
  for (const unsigned char c : text)
    s += (std::isalnum(c) || c == '.' || c == '_' || c == '-') ? char(c) : '_';
  while (!s.empty() && s[0] == '.') s[0] = '_';
  if (s.size() > kMaxDiveNameLength) s.resize(kMaxDiveNameLength);
  return s.empty() ? "dive" : s;
}

std::string RelativePathText(const fs::path& path, const fs::path& base_dir) {
  const fs::path p = fs::absolute(path).lexically_normal();
  const fs::path base = fs::absolute(base_dir).lexically_normal();
  const fs::path rel = p.lexically_relative(base);
  if (rel.empty() || *rel.begin() == "..") return p.generic_string();
  return rel.generic_string();
}

std::string ManifestToYaml(const Manifest& m, const fs::path& base_dir) {
  YAML::Emitter out;
  out << YAML::Comment(
      "reefmesh batch manifest (docs/batch.md): one entry per dive; edit freely.\n"
      "Paths are relative to this file's folder.");
  out << YAML::BeginMap;
  out << YAML::Key << "version" << YAML::Value << kManifestVersion;
  out << YAML::Key << "dives" << YAML::Value << YAML::BeginSeq;
  for (const DiveEntry& d : m.dives) {
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << d.name;
    out << YAML::Key << "left" << YAML::Value;
    EmitPathList(out, d.left, base_dir);
    out << YAML::Key << "right" << YAML::Value;
    EmitPathList(out, d.right, base_dir);
    if (!d.calib.empty())
      out << YAML::Key << "calib" << YAML::Value << RelativePathText(d.calib, base_dir);
    if (!d.gt.empty()) out << YAML::Key << "gt" << YAML::Value << RelativePathText(d.gt, base_dir);
    if (d.offset_frames) out << YAML::Key << "offset" << YAML::Value << *d.offset_frames;
    if (!d.overrides.empty()) out << YAML::Key << "set" << YAML::Value << d.overrides;
    if (!d.warnings.empty()) out << YAML::Key << "warnings" << YAML::Value << d.warnings;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "unmatched" << YAML::Value << YAML::BeginSeq;
  for (const UnmatchedEntry& u : m.unmatched) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "path" << YAML::Value << RelativePathText(u.path, base_dir);
    out << YAML::Key << "reason" << YAML::Value << u.reason;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::EndMap;
  if (!out.good()) throw ProcessingError("cannot write the manifest: " + out.GetLastError());
  return std::string(out.c_str()) + "\n";
}

nlohmann::json DiveInputsJson(const DiveEntry& d, const fs::path& base_dir) {
  auto paths = [&](const std::vector<fs::path>& list) {
    nlohmann::json a = nlohmann::json::array();
    for (const fs::path& p : list) a.push_back(RelativePathText(p, base_dir));
    return a;
  };
  auto optional_path = [&](const fs::path& p) {
    return p.empty() ? nlohmann::json() : nlohmann::json(RelativePathText(p, base_dir));
  };
  return {{"left", paths(d.left)},
          {"right", paths(d.right)},
          {"calib", optional_path(d.calib)},
          {"gt", optional_path(d.gt)},
          {"offset", d.offset_frames ? nlohmann::json(*d.offset_frames) : nlohmann::json()},
          {"set", d.overrides}};
}

std::string DiveFingerprint(const DiveEntry& dive, const fs::path& base_dir) {
  // FNV-1a 64: stable across runs and builds (std::hash is not).
  constexpr uint64_t kFnvOffset = 14695981039346656037ull;
  constexpr uint64_t kFnvPrime = 1099511628211ull;
  uint64_t h = kFnvOffset;
  for (const unsigned char c : DiveInputsJson(dive, base_dir).dump()) {
    h ^= c;
    h *= kFnvPrime;
  }
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(h));
  return text;
}

void WriteManifest(const Manifest& manifest, const fs::path& path) {
  const fs::path base = fs::absolute(path).parent_path();
  fs::create_directories(base);
  WriteTextAtomically(path.string(), ManifestToYaml(manifest, base));
}

Manifest ParseManifest(const std::string& text, const fs::path& base_dir,
                       const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap())
    throw InputError(source + ": expected a mapping with version, dives, unmatched");
  RejectUnknownKeys(root, kTopKeys, source);
  int version = 0;
  try {
    version = root["version"] ? root["version"].as<int>() : 0;
  } catch (const YAML::Exception&) {
  }
  if (version != kManifestVersion) {
    throw InputError(source + ": 'version' must be " + std::to_string(kManifestVersion) +
                     " (a manifest from reefmesh batch scan)");
  }
  const fs::path base = fs::absolute(base_dir).lexically_normal();
  Manifest m;
  m.base_dir = base;
  const YAML::Node dives = root["dives"];
  if (dives && !dives.IsNull() && !dives.IsSequence())
    throw InputError(source + ": 'dives' must be a list");
  std::set<std::string> names;
  if (dives && dives.IsSequence()) {
    for (size_t i = 0; i < dives.size(); ++i) {
      DiveEntry d = ParseDive(dives[i], i, base, source);
      if (!names.insert(d.name).second) {
        throw InputError(source + ": dives[" + std::to_string(i) + "]: duplicate name '" + d.name +
                         "' (names must be unique: each is a dive's output folder)");
      }
      m.dives.push_back(std::move(d));
    }
  }
  const YAML::Node unmatched = root["unmatched"];
  if (unmatched && !unmatched.IsNull() && !unmatched.IsSequence()) {
    throw InputError(source + ": 'unmatched' must be a list");
  }
  if (unmatched && unmatched.IsSequence()) {
    for (size_t i = 0; i < unmatched.size(); ++i) {
      const std::string where = source + ": unmatched[" + std::to_string(i) + "]";
      const YAML::Node u = unmatched[i];
      if (!u.IsMap()) throw InputError(where + ": expected a mapping with path and reason");
      RejectUnknownKeys(u, kUnmatchedKeys, where);
      UnmatchedEntry e;
      if (!u["path"]) throw InputError(where + ": 'path' is missing");
      e.path = Resolve(Scalar(u["path"], where, "path"), base);
      if (u["reason"] && u["reason"].IsScalar()) e.reason = u["reason"].Scalar();
      m.unmatched.push_back(std::move(e));
    }
  }
  return m;
}

Manifest ReadManifest(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot read the manifest");
  std::stringstream text;
  text << in.rdbuf();
  return ParseManifest(text.str(), fs::absolute(path).parent_path(), path.string());
}

}  // namespace reefmesh
