#pragma once
// Joining the segments of one run after tracking was lost (`reefmesh run`, issue 7 item 1): when
// a pair cannot be registered, the map builder starts a new segment in that pair's own frame. A
// blurred stretch or a burst of snow usually leaves the two segments' ends over the same ground,
// so at the end of the run each segment is registered to the one before it from their end pairs
// (AlignSegments: the last pairs of the earlier segment against the first pairs of the later, both
// metric, so rigid) and, where that succeeds, moved into its frame and appended to it: poses,
// landmarks, COLMAP observations and the surface (the later segment's mesh vertices re-fused with
// their cells' weights, as `reefmesh merge` does). A segment that cannot be joined stays on its
// own. No threads, no I/O: the pairs' map inputs come from a loader (the pipeline reads the
// pair checkpoints).
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "io/calibration.h"
#include "mesh/height_map.h"
#include "sfm/pair_observation.h"
#include "sfm/segment_alignment.h"
#include "util/status.h"

namespace reefmesh {

struct MapSegment;

struct SegmentJoinOptions {
  // Register each segment to the one before it at the end of the run and join those that fit.
  bool enabled = true;
  // Pairs taken from each side of a break: the earlier segment's last, the later one's first.
  int end_pairs = 3;
  // The registration of the two ends (rigid_3d or pnp, thresholds, inliers needed).
  SegmentAlignmentOptions alignment;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("end_pairs", end_pairs);
    v("alignment", alignment);
  }
};

// One break between consecutive segments (indices as the map builder numbered them).
struct SegmentJoin {
  int earlier = 0, later = 0;
  bool joined = false;
  SegmentAlignment alignment;  // status, matches, inliers, earlier_from_later
  // Why the ends could not be loaded (the loader threw InputError: a damaged checkpoint, say);
  // empty otherwise. Such a break is not joined and the others go on.
  std::string error;
};

// The map input of pair `pair_index` (PairObservation::pair_index) of the run.
using PairObservationLoader = std::function<PairObservation(int64_t pair_index)>;

// Joins, in order, every segment k >= 1 whose first pairs register to segment k - 1's last (or,
// if k - 1 was itself joined, to the segment that now holds it). Joined segments are removed from
// `segments`; `new_index[k]` gets the index (in the shrunk vector) that now holds old segment k.
// `fusion` re-fuses the joined surfaces. Throws InputError for options failing Check().
std::vector<SegmentJoin> JoinSegments(std::vector<MapSegment>* segments,
                                      const PairObservationLoader& load,
                                      const StereoCalibration& calibration,
                                      const SegmentJoinOptions& options,
                                      std::vector<int>* new_index);

// Moves `later` into `earlier`'s frame (earlier_from_later) and appends it: pairs, pair images,
// landmarks (tracks re-slotted) and the surface. Both must have a surface.
void AppendSegment(MapSegment* earlier, MapSegment&& later,
                   const Eigen::Isometry3d& earlier_from_later);

}  // namespace reefmesh
