#pragma once
// The map's files in a run's output folder: mesh.ply, points.ply, trajectory.txt, the COLMAP text
// model (colmap/), metrics.csv and preview.png; one set per segment (segment 0 at the top,
// segment k under segments/<k>/). Every file is written atomically.
#include <string>

#include <nlohmann/json.hpp>

#include "config.h"
#include "io/calibration.h"
#include "sfm/map_builder.h"

namespace reefmesh {

// What a snapshot mid-dive writes: mesh.ply and trajectory.txt only.
void WriteMapSnapshot(const std::string& dir, const MapSegment& segment);

// Writes every map output of one segment into dir and returns its summary for run.json (counts,
// reef metrics over the whole mesh). Throws ProcessingError when a write fails.
nlohmann::json WriteMapOutputs(const std::string& dir, const MapSegment& segment,
                               const StereoCalibration& calibration, const Config& config);

}  // namespace reefmesh
