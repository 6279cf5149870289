#pragma once
// `reefmesh merge`: one map from the segment runs of a dive split across nodes
// (`reefmesh run --segment START:END`, each with its own world frame, sharing no state).
//
// The segments are ordered by their start time. Each is registered to the one before it from
// their overlap alone (src/sfm/segment_alignment: descriptor matches between the overlap pairs'
// checkpoints, poses from each trajectory.txt, a robust rigid fit), and the transforms are chained
// into the first segment's frame (the left camera of its first pair). The merged trajectory takes
// every pair once (before the middle of an overlap from the earlier segment, after it from the
// later one); the merged surface is re-fused into one new height map (merge.surface). A join that
// fails (too few inliers) starts a new group in its own frame under DIR/segments/<k>/ (k: the
// group's first segment), said in merge.json and on stderr: never a silent wrong merge.

#include <string>
#include <vector>

#include "config.h"

namespace reefmesh {

struct MergeCommandArgs {
  std::vector<std::string> segment_dirs;  // output folders of `reefmesh run` (any order)
  std::string out_dir;
  std::string calib_path;  // for merge.alignment.method pnp; empty: run.json's calibration
};

struct MergeSummary {
  int segments = 0;
  int groups = 0;  // 1 when every join succeeded
  int failed_joins = 0;
};

// Throws InputError for a folder that is not a finished run (no run.json, trajectory.txt,
// pairs.csv or a pair's checkpoint), ProcessingError for failed writes.
MergeSummary MergeSegments(const MergeCommandArgs& args, const Config& config);

}  // namespace reefmesh
