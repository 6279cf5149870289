#pragma once
// Options of `reefmesh merge`: joining the segment runs of one dive into one map.

#include <array>
#include <span>

#include "sfm/segment_alignment.h"
#include "util/check.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// What the merged surface is fused from.
enum class MergeSurface {
  kPairPoints,    // every pair's stereo and dense points (pairs/<i>/map_input.bin), final poses
  kMeshVertices,  // the segments' mesh.ply vertices, moved into the merged frame
};
constexpr std::array<EnumName<MergeSurface>, 2> kMergeSurfaceNames{{
    {MergeSurface::kPairPoints, "pair_points"},
    {MergeSurface::kMeshVertices, "mesh_vertices"},
}};
constexpr std::span<const EnumName<MergeSurface>> EnumNames(MergeSurface) {
  return kMergeSurfaceNames;
}

struct MergeOptions {
  // Registration of each segment to the one before it, from their overlap alone.
  SegmentAlignmentOptions alignment;
  // Merged surface source: mesh_vertices re-fuses the segments' mesh vertices (each one cell's
  // weight; both segments' vertices in an overlap) into one new height map with map.fusion;
  // pair_points re-fuses each pair once (before the middle of an overlap from the earlier segment,
  // after it from the later) from its checkpoint with the map's weights. mesh_vertices measured
  // better or equal on median and completeness on both test dives (docs/segments.md).
  MergeSurface surface = MergeSurface::kMeshVertices;

  Status Check() const { return alignment.Check().WithPrefix("alignment."); }
  template <typename V>
  void Visit(V& v) {
    v("alignment", alignment);
    v("surface", surface);
  }
};

}  // namespace reefmesh
