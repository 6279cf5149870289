#pragma once
// `reefmesh pair`: the paper's pipeline on one stereo pair, outputs written to a folder.

#include <string>

#include <nlohmann/json.hpp>

#include "config.h"
#include "reconstruct/pair_reconstruction.h"

namespace reefmesh {

struct PairCommandArgs {
  std::string left_path;   // left image
  std::string right_path;  // right image
  std::string calib_path;  // stereo calibration; empty for matches only
  std::string out_dir;     // output folder (created)
};

// Counts, statuses and timings of one reconstructed pair, as written to stats.json.
nlohmann::json PairStatsJson(const PairResult& result);

// Side-by-side picture of the pair with kept matches (green) and dropped ones (red).
cv::Mat DrawPairMatches(const cv::Mat& left, const cv::Mat& right, const PairResult& result);

// Writes points.ply and mesh.ply (valid points only; the mesh shares the points' vertices).
void WritePairGeometry(const std::string& out_dir, const PairResult& result);

// Runs the pair and writes points.ply, mesh.ply (with a calibration), matches.png and
// stats.json into out_dir, each atomically. Returns the pair's status; throws InputError for
// bad inputs and ProcessingError for failed writes.
PairStatus RunPairCommand(const PairCommandArgs& args, const Config& config);

}  // namespace reefmesh
