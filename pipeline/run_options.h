#pragma once
// Options of the whole-dive commands (`run`, `extract`): scheduling and outputs.

#include "util/check.h"
#include "util/status.h"

namespace reefmesh {

struct RunOptions {
  // Worker threads of the flow graph's arena; 0 uses every core.
  int threads = 0;
  // Stereo pairs in flight between the source and the sink (bounds memory, not the dive length).
  int max_pairs_in_flight = 4;
  // Seconds between plain progress lines when stderr is not a terminal.
  double progress_interval_s = 5.0;
  // Write each pair's valid points to pairs/<index>/points.ply.
  bool write_pair_points = true;
  // Write the map's mesh, points and trajectory every this many pairs (0: at the end only), so
  // that a user can look at the map mid-dive.
  int snapshot_every_pairs = 10;
  // A segment run (--segment START:END) also covers this many seconds after END, so that
  // consecutive segments share a stretch of the dive from which `reefmesh merge` registers one to
  // the other: at 0.4 m/s and 2 m altitude, 5 s is about one image footprint of travel.
  double segment_overlap_s = 5.0;
  // Hand the allocator's free memory back to the system after every this many pairs (0: never):
  // otherwise the peak of a moment when pairs, adjustment and motion stereo overlap stays
  // resident, and a long dive's RSS climbs with the number of such peaks.
  int release_memory_every_pairs = 1;

  Status Check() const {
    return FirstError({CheckRange("threads", threads, 0, 1024),
                       CheckRange("max_pairs_in_flight", max_pairs_in_flight, 1, 1024),
                       CheckPositive("progress_interval_s", progress_interval_s),
                       CheckAtLeast("snapshot_every_pairs", snapshot_every_pairs, 0),
                       CheckAtLeast("segment_overlap_s", segment_overlap_s, 0.0),
                       CheckAtLeast("release_memory_every_pairs", release_memory_every_pairs, 0)});
  }
  template <typename V>
  void Visit(V& v) {
    v("threads", threads);
    v("max_pairs_in_flight", max_pairs_in_flight);
    v("progress_interval_s", progress_interval_s);
    v("write_pair_points", write_pair_points);
    v("snapshot_every_pairs", snapshot_every_pairs);
    v("segment_overlap_s", segment_overlap_s);
    v("release_memory_every_pairs", release_memory_every_pairs);
  }
};

}  // namespace reefmesh
