#pragma once
// The whole configuration: one section per stage, each mapping one to one onto that stage's
// Options struct. config/default.yaml documents every key with its default.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "geometry/dense_stereo.h"
#include "io/video_reader.h"
#include "merge_options.h"
#include "mesh/preview.h"
#include "mesh/reef_metrics.h"
#include "reconstruct/pair_reconstruction.h"
#include "run_options.h"
#include "select/pair_selector.h"
#include "sfm/map_builder.h"
#include "sync/sync.h"
#include "util/options_io.h"
#include "util/status.h"

namespace reefmesh {

struct Config {
  // The per-pair stages; their sections (enhance, features, match, ...) sit at the top level.
  PairOptions pair;
  // Video decoding.
  VideoReaderOptions video;
  // Synchronisation of the right camera to the left.
  SyncOptions sync;
  // Stereo pair selection by sharpness and overlap.
  SelectOptions select;
  // Scheduling and outputs of whole-dive runs.
  RunOptions run;
  // Dense points by semi-global matching, fused into the map between the features.
  DenseStereoOptions dense;
  // The growing map: registration, bundle adjustment, fusion.
  MapOptions map;
  // Reef metrics of the mesh per cell of the seafloor plane (metrics.csv).
  MetricsOptions metrics;
  // The shaded top view of the mesh with the camera track (preview.png).
  PreviewOptions preview;
  // Joining segment runs of one dive (reefmesh merge).
  MergeOptions merge;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    pair.Visit(v);
    v("video", video);
    v("sync", sync);
    v("select", select);
    v("run", run);
    v("dense", dense);
    v("map", map);
    v("metrics", metrics);
    v("preview", preview);
    v("merge", merge);
  }
};

// Builds the YAML tree of a configuration: `config_path` (if not empty), then each "key=value" of
// `overrides` in order. Throws InputError for a missing file, bad YAML or a malformed override.
YAML::Node LoadConfigTree(const std::string& config_path, const std::vector<std::string>& overrides);

// Defaults of T, then `config_path` (if not empty), then `overrides`; then T::Check(). Throws
// InputError naming the file, key and value for an unknown key, a value of the wrong type or one
// that fails Check(). Any Options struct with Visit and Check can be loaded this way.
template <typename T>
T LoadOptionsFromFiles(const std::string& config_path, const std::vector<std::string>& overrides) {
  const YAML::Node root = LoadConfigTree(config_path, overrides);
  const std::string where = config_path.empty() ? "" : config_path + ": ";
  T options;
  try {
    ReadOptions(root, "", options);
  } catch (const InputError& e) {
    throw InputError(where + e.what());
  }
  const Status status = options.Check();
  if (!status.ok()) throw InputError(where + status.message());
  return options;
}

// The main configuration (config/default.yaml).
inline Config LoadConfig(const std::string& config_path, const std::vector<std::string>& overrides) {
  return LoadOptionsFromFiles<Config>(config_path, overrides);
}

// The effective configuration as JSON (for stats.json and run.json).
nlohmann::json ConfigToJson(const Config& config);

}  // namespace reefmesh
