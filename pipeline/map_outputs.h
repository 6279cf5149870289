#pragma once
// The map's files in a run's output folder: mesh.ply, points.ply, trajectory.txt, the COLMAP text
// model (colmap/), metrics.csv and preview.png; one set per segment (segment 0 at the top,
// segment k under segments/<k>/). Every file is written atomically.
#include <nlohmann/json.hpp>
#include <string>

#include "config.h"
#include "io/calibration.h"
#include "io/dive_gt.h"
#include "io/ply.h"
#include "sfm/map_builder.h"

namespace reefmesh {

// What a snapshot mid-dive writes: mesh.ply and trajectory.txt only.
void WriteMapSnapshot(const std::string& dir, const MapSegment& segment);

// What a map's files are made of: a run's map segment, or the merge of segment runs.
struct MapProducts {
  FusedMesh mesh;                          // world frame
  std::vector<PlyVertex> points;           // landmarks, world frame
  std::vector<TrajectoryPose> trajectory;  // the left camera of every pair, in order
  FusionStats fusion;                      // of the height map the mesh came from
};

// Writes mesh.ply, points.ply, trajectory.txt, metrics.csv and preview.png (not the COLMAP model)
// into dir and returns their summary (counts, fusion, reef metrics). ProcessingError when a
// write fails.
nlohmann::json WriteMapProducts(const std::string& dir, const MapProducts& products,
                                const Config& config);

// Writes every map output of one segment into dir and returns its summary for run.json (counts,
// reef metrics over the whole mesh). Throws ProcessingError when a write fails.
nlohmann::json WriteMapOutputs(const std::string& dir, const MapSegment& segment,
                               const StereoCalibration& calibration, const Config& config);

}  // namespace reefmesh
