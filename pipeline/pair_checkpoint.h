#pragma once
// The per-pair checkpoint of a whole-dive run: a pair's map input, written once the pair is
// finished, so that a resumed run feeds the map exactly the same inputs in the same order and
// rebuilds the same map (poses, mesh) without recomputing any pair.
#include <string>

#include "sfm/pair_observation.h"

namespace reefmesh {

// Writes `pair` to `path` atomically (binary, little-endian, versioned). Throws ProcessingError
// when writing fails.
void WritePairCheckpoint(const std::string& path, const PairObservation& pair);

// Reads a checkpoint; throws InputError for a missing, truncated or foreign file.
PairObservation ReadPairCheckpoint(const std::string& path);

}  // namespace reefmesh
