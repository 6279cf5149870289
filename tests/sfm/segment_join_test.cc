#include "sfm/segment_join.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "sfm/map_builder.h"
#include "util/status.h"

// The joins themselves, on a synthetic transect whose registrations are refused, are tested
// through MapBuilder::JoinSegments in map_builder_test.cc. Here: appending one segment to another.
namespace reefmesh {
namespace {

// A segment of one pair at `world_from_left`, one landmark seen by it, and a flat 20 x 20 cm
// surface (2 cm cells, one confirmed sample each) at height `z_m` of its world.
MapSegment OnePairSegment(int64_t pair_index, const Eigen::Isometry3d& world_from_left, double x0_m,
                          double z_m) {
  MapSegment s;
  MapPair p;
  p.pair_index = pair_index;
  p.left_frame = 10 * pair_index;
  p.world_from_left = world_from_left;
  p.final = true;
  s.pairs.push_back(p);
  s.images.emplace_back();
  s.images.back().left_point_ids.push_back(pair_index);
  MapPoint point;
  point.id = pair_index;
  point.point_in_world = Eigen::Vector3d(x0_m, 0.05, z_m);
  point.track = {{0, 7}};
  s.points.push_back(point);
  s.surface = std::make_unique<HeightMap>(Eigen::Isometry3d::Identity(), FusionOptions{});
  for (int ix = 0; ix < 10; ++ix) {
    for (int iy = 0; iy < 10; ++iy) {
      s.surface->Add(Eigen::Vector3d(x0_m + 0.02 * ix + 0.01, 0.02 * iy + 0.01, z_m),
                     cv::Vec3b(1, 2, 3), 1.0);
    }
  }
  s.surface->UpdateMesh();
  return s;
}

TEST(SegmentJoinTest, AppendedSegmentMovesIntoTheEarlierFrameWithItsTracksReSlotted) {
  MapSegment earlier = OnePairSegment(0, Eigen::Isometry3d::Identity(), 0.0, 0.0);
  // The later segment's world is the earlier's shifted by 0.1 m in x and 0.5 m down: its ground
  // (x 0..0.2, z 0.5 in its own world) is the earlier's x 0.1..0.3, z 0, half over it.
  Eigen::Isometry3d earlier_from_later = Eigen::Isometry3d::Identity();
  earlier_from_later.translation() = Eigen::Vector3d(0.1, 0.0, -0.5);
  MapSegment later = OnePairSegment(1, Eigen::Isometry3d::Identity(), 0.0, 0.5);
  later.points[0].id = 0;  // as the earlier one's
  later.images[0].left_point_ids = {0};
  AppendSegment(&earlier, std::move(later), earlier_from_later);

  ASSERT_EQ(earlier.pairs.size(), 2u);
  EXPECT_EQ(earlier.pairs[1].pair_index, 1);
  EXPECT_TRUE(earlier.pairs[1].world_from_left.isApprox(earlier_from_later));
  ASSERT_EQ(earlier.images.size(), 2u);
  // Landmark ids stay unique (both segments numbered theirs from their own start).
  EXPECT_EQ(earlier.points[0].id, 0);
  EXPECT_EQ(earlier.points[1].id, 1);
  EXPECT_EQ(earlier.images[1].left_point_ids, std::vector<int64_t>{1});
  ASSERT_EQ(earlier.points.size(), 2u);
  EXPECT_TRUE(earlier.points[1].point_in_world.isApprox(Eigen::Vector3d(0.1, 0.05, 0.0)));
  ASSERT_EQ(earlier.points[1].track.size(), 1u);
  EXPECT_EQ(earlier.points[1].track[0], (std::pair<int, int>{1, 7}));
  // 100 cells each, 50 shared: 150 vertices, all at height 0.
  const FusedMesh mesh = earlier.surface->Mesh();
  EXPECT_EQ(mesh.vertices.size(), 150u);
  for (const Eigen::Vector3d& v : mesh.vertices) EXPECT_NEAR(v.z(), 0.0, 1e-9);
}

TEST(SegmentJoinTest, BadOptionsNameTheKey) {
  SegmentJoinOptions options;
  options.end_pairs = 0;
  EXPECT_NE(options.Check().message().find("end_pairs"), std::string::npos);
  options = SegmentJoinOptions{};
  options.alignment.min_inliers = 1;
  EXPECT_NE(options.Check().message().find("alignment.min_inliers"), std::string::npos);
  MapSegment a = OnePairSegment(0, Eigen::Isometry3d::Identity(), 0.0, 0.0), b;
  EXPECT_THROW(AppendSegment(&a, std::move(b), Eigen::Isometry3d::Identity()), InputError);
}

}  // namespace
}  // namespace reefmesh
