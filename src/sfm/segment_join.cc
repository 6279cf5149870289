#include "sfm/segment_join.h"

#include <algorithm>
#include <numeric>
#include <utility>

#include "sfm/map_builder.h"
#include "util/check.h"

namespace reefmesh {

Status SegmentJoinOptions::Check() const {
  return FirstError(
      {CheckAtLeast("end_pairs", end_pairs, 1), alignment.Check().WithPrefix("alignment.")});
}

void AppendSegment(MapSegment* earlier, MapSegment&& later,
                   const Eigen::Isometry3d& earlier_from_later) {
  if (!earlier->surface || !later.surface) {
    throw InputError("AppendSegment: both segments need a surface");
  }
  const int slot_offset = static_cast<int>(earlier->pairs.size());
  // Landmark ids are unique within a segment only: the later ones move past the earlier's.
  int64_t id_offset = 0;
  for (const MapPoint& p : earlier->points) id_offset = std::max(id_offset, p.id + 1);
  for (const MapPairImages& im : earlier->images) {
    for (int64_t id : im.left_point_ids) id_offset = std::max(id_offset, id + 1);
    for (int64_t id : im.right_point_ids) id_offset = std::max(id_offset, id + 1);
  }
  for (MapPair p : later.pairs) {
    p.world_from_left = earlier_from_later * p.world_from_left;
    earlier->pairs.push_back(p);
  }
  for (MapPairImages& im : later.images) {
    for (int64_t& id : im.left_point_ids) id += id_offset;
    for (int64_t& id : im.right_point_ids) id += id_offset;
    earlier->images.push_back(std::move(im));
  }
  for (MapPoint p : later.points) {
    p.id += id_offset;
    p.point_in_world = earlier_from_later * p.point_in_world;
    for (auto& [slot, keypoint] : p.track) slot += slot_offset;
    earlier->points.push_back(std::move(p));
  }
  // The later surface's confirmed cells, each with its weight, so that they are confirmed again
  // where no earlier cell disagrees (as `reefmesh merge` fuses segments).
  const FusedMesh mesh = later.surface->Mesh();
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    earlier->surface->Add(earlier_from_later * mesh.vertices[i], mesh.colors[i], mesh.weights[i]);
  }
  earlier->surface->UpdateMesh();
}

std::vector<SegmentJoin> JoinSegments(std::vector<MapSegment>* segments,
                                      const PairObservationLoader& load,
                                      const StereoCalibration& calibration,
                                      const SegmentJoinOptions& options,
                                      std::vector<int>* new_index) {
  if (Status s = options.Check(); !s.ok()) throw InputError("join options: " + s.message());
  const int n = static_cast<int>(segments->size());
  new_index->resize(n);
  std::iota(new_index->begin(), new_index->end(), 0);
  std::vector<SegmentJoin> joins;
  if (!options.enabled || n < 2) return joins;

  // holder[k]: the old segment that now holds segment k; holder_from[k]: that one's world from
  // segment k's world.
  std::vector<int> holder = *new_index;
  std::vector<Eigen::Isometry3d> holder_from(n, Eigen::Isometry3d::Identity());
  for (int k = 1; k < n; ++k) {
    const MapSegment& earlier = (*segments)[k - 1];
    const MapSegment& later = (*segments)[k];
    SegmentJoin join{k - 1, k, false, {}, {}};
    if (earlier.pairs.empty() || later.pairs.empty() || !earlier.surface || !later.surface) {
      joins.push_back(join);
      continue;
    }
    // The earlier segment's last pairs and the later one's first, in their segments' worlds.
    const size_t e_count = std::min<size_t>(options.end_pairs, earlier.pairs.size());
    const size_t l_count = std::min<size_t>(options.end_pairs, later.pairs.size());
    std::vector<PairObservation> observations;  // reserved: the posed pairs point into it
    observations.reserve(e_count + l_count);
    std::vector<PosedPair> e_posed, l_posed;
    try {
      for (size_t i = earlier.pairs.size() - e_count; i < earlier.pairs.size(); ++i) {
        observations.push_back(load(earlier.pairs[i].pair_index));
        e_posed.push_back({&observations.back(), earlier.pairs[i].world_from_left});
      }
      for (size_t i = 0; i < l_count; ++i) {
        observations.push_back(load(later.pairs[i].pair_index));
        l_posed.push_back({&observations.back(), later.pairs[i].world_from_left});
      }
    } catch (const InputError& e) {
      join.error = e.what();
      joins.push_back(join);
      continue;
    }
    join.alignment = AlignSegments(e_posed, l_posed, calibration, options.alignment);
    join.joined = join.alignment.status == SegmentAlignmentStatus::kOk;
    if (join.joined) {
      holder[k] = holder[k - 1];
      holder_from[k] = holder_from[k - 1] * join.alignment.earlier_from_later;
    }
    joins.push_back(join);
  }

  // Append every joined segment to its holder (in order, so pairs stay in time order), then drop
  // the joined ones.
  for (int k = 1; k < n; ++k) {
    if (holder[k] == k) continue;
    AppendSegment(&(*segments)[holder[k]], std::move((*segments)[k]), holder_from[k]);
  }
  std::vector<MapSegment> kept;
  std::vector<int> index_of_holder(n, -1);
  for (int k = 0; k < n; ++k) {
    if (holder[k] != k) continue;
    index_of_holder[k] = static_cast<int>(kept.size());
    kept.push_back(std::move((*segments)[k]));
  }
  for (int k = 0; k < n; ++k) (*new_index)[k] = index_of_holder[holder[k]];
  *segments = std::move(kept);
  return joins;
}

}  // namespace reefmesh
