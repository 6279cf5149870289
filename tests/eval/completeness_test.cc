#include "eval/completeness.h"

#include <gtest/gtest.h>

#include "synthetic_dive.h"

namespace reefmesh {
namespace {

// Flat floor at z = 0 over x in [-1, 1], y in [-0.5, 0.5] with a 0.4 m ridge along x = 0.
HeightGrid RidgeGrid() {
  HeightGrid g;
  g.rows = 11;
  g.cols = 21;
  g.origin_x_m = -1;
  g.origin_y_m = -0.5;
  g.spacing_m = 0.1;
  g.height_m.assign(g.rows * g.cols, 0.0f);
  for (int r = 0; r < g.rows; ++r) g.height_m[r * g.cols + 10] = 0.4f;
  return g;
}

// Wide-angle camera 0.5 m above x = -0.3 looking straight down: sees x in [-1, 0.5].
struct RidgeScene {
  HeightSurface surface{RidgeGrid(), SurfaceOptions{}};
  StereoCalibration calib = [] {
    StereoCalibration c = testing::MakeCalibration();
    c.K1 = cv::Matx33d(100, 0, 160, 0, 100, 120, 0, 0, 1);
    c.D1 = {0, 0, 0, 0, 0};
    return c;
  }();
  std::vector<Eigen::Isometry3d> poses = [] {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
    T.translation() = Eigen::Vector3d(-0.3, 0, 0.5);
    return std::vector<Eigen::Isometry3d>{T};
  }();
};

TEST(CompletenessTest, TheRidgeHidesTheFloorBehindIt) {
  const RidgeScene s;
  const LeftCameraModel camera(s.calib);
  CompletenessOptions options;
  options.occlusion_test = false;
  const CompletenessStats open = ScoreCompleteness({}, s.surface, camera, s.poses, options);
  options.occlusion_test = true;
  const CompletenessStats occluded = ScoreCompleteness({}, s.surface, camera, s.poses, options);
  // The shadow: from the crest at x = 0 to the edge of view at x = 0.5 over the full 1 m of y,
  // 1250 cells of 2 cm (a little less: the last 1 cm of each line of sight is not tested).
  EXPECT_GT(open.seen_cells - occluded.seen_cells, 1100);
  EXPECT_LE(open.seen_cells - occluded.seen_cells, 1250);
  EXPECT_EQ(occluded.covered_cells, 0);  // no vertices
  EXPECT_DOUBLE_EQ(occluded.fraction, 0.0);
}

TEST(CompletenessTest, CoverageNeedsAVertexWithinTheRadius) {
  const RidgeScene s;
  const LeftCameraModel camera(s.calib);
  CompletenessOptions options;
  options.occlusion_test = false;
  // One vertex 4 cm above the floor at (-0.5, 0) covers the cell centres within 5 cm of it.
  const CompletenessStats one =
      ScoreCompleteness({Eigen::Vector3d(-0.5, 0, 0.04)}, s.surface, camera, s.poses, options);
  // That is a 3 cm horizontal radius: the four centres at (+-1 cm, +-1 cm); the next ones are
  // 3.16 cm away.
  EXPECT_EQ(one.covered_cells, 4);
  options.coverage_radius_m = 0.03;
  const CompletenessStats none =
      ScoreCompleteness({Eigen::Vector3d(-0.5, 0, 0.04)}, s.surface, camera, s.poses, options);
  EXPECT_EQ(none.covered_cells, 0);
}

TEST(CompletenessTest, TheCellMapShowsWhereTheHolesAre) {
  const RidgeScene s;
  const LeftCameraModel camera(s.calib);
  CompletenessOptions options;
  options.occlusion_test = false;
  const CompletenessStats one =
      ScoreCompleteness({Eigen::Vector3d(-0.5, 0, 0.04)}, s.surface, camera, s.poses, options);
  ASSERT_EQ(one.cell_state.size(), static_cast<size_t>(one.grid_nx) * one.grid_ny);
  int covered = 0, missed = 0;
  for (int j = 0; j < one.grid_ny; ++j) {
    for (int i = 0; i < one.grid_nx; ++i) {
      const CellCoverage c = one.cell_state[static_cast<size_t>(j) * one.grid_nx + i];
      if (c == CellCoverage::kCovered) {
        ++covered;
        // The covered centres are the four around (-0.5, 0): x = -1 + (i + 0.5) 0.02.
        EXPECT_NEAR(-1 + (i + 0.5) * 0.02, -0.5, 0.011);
        EXPECT_NEAR(-0.5 + (j + 0.5) * 0.02, 0.0, 0.011);
      }
      if (c == CellCoverage::kMissed) ++missed;
      // The camera sees x up to 0.5 only.
      if (-1 + (i + 0.5) * 0.02 > 0.52) {
        EXPECT_EQ(c, CellCoverage::kUnseen);
      }
    }
  }
  EXPECT_EQ(covered, one.covered_cells);
  EXPECT_EQ(missed, one.seen_cells - one.covered_cells);
}

TEST(CompletenessTest, NothingBehindTheCameraIsSeen) {
  RidgeScene s;
  s.poses[0].linear() = Eigen::Matrix3d::Identity();  // looking up
  const CompletenessStats stats =
      ScoreCompleteness({}, s.surface, LeftCameraModel(s.calib), s.poses, CompletenessOptions{});
  EXPECT_EQ(stats.seen_cells, 0);
  EXPECT_TRUE(std::isnan(stats.fraction));
}

}  // namespace
}  // namespace reefmesh
