#include "eval/height_surface.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "synthetic_dive.h"

namespace reefmesh {
namespace {

// A tilted plane z = a x + b y + c sampled on a grid: every interpolant is the plane itself.
HeightGrid PlaneGrid(double a, double b, double c) {
  HeightGrid g;
  g.rows = 11;
  g.cols = 21;
  g.origin_x_m = -1;
  g.origin_y_m = -0.5;
  g.spacing_m = 0.1;
  for (int r = 0; r < g.rows; ++r) {
    for (int col = 0; col < g.cols; ++col) {
      g.height_m.push_back(static_cast<float>(a * (g.origin_x_m + col * g.spacing_m) +
                                              b * (g.origin_y_m + r * g.spacing_m) + c));
    }
  }
  return g;
}

TEST(HeightSurfaceTest, BilinearHeightMatchesSamplesAndMidpoints) {
  const HeightGrid g = testing::MakeGrid();
  const HeightSurface s(g, SurfaceOptions{});
  EXPECT_NEAR(s.HeightAt(g.origin_x_m + 7 * g.spacing_m, g.origin_y_m + 3 * g.spacing_m),
              g.at(3, 7), 1e-12);
  const double mid = s.HeightAt(g.origin_x_m + 7.5 * g.spacing_m, g.origin_y_m + 3.5 * g.spacing_m);
  EXPECT_NEAR(mid, (g.at(3, 7) + g.at(3, 8) + g.at(4, 7) + g.at(4, 8)) / 4.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.HeightAt(s.max_x() + 1, s.max_y() + 1), g.at(g.rows - 1, g.cols - 1));
}

TEST(HeightSurfaceTest, DistanceToTiltedPlaneIsPerpendicularNotVertical) {
  const double a = 0.5, b = -0.25, c = 0.1;
  const HeightSurface s(PlaneGrid(a, b, c), SurfaceOptions{});
  const Eigen::Vector3d n = Eigen::Vector3d(-a, -b, 1).normalized();
  const Eigen::Vector3d on(0.123, 0.0456, a * 0.123 + b * 0.0456 + c);
  for (double offset : {0.005, -0.02, 0.1}) {
    const SurfacePoint q = s.Closest(on + offset * n);
    EXPECT_NEAR(q.distance_m, std::abs(offset), 1e-6) << offset;
    EXPECT_NEAR(q.signed_distance_m, offset, 1e-6) << offset;
    EXPECT_LT((q.point - on).norm(), 1e-6);
    EXPECT_NEAR(q.normal.dot(n), 1.0, 1e-6);
  }
}

TEST(HeightSurfaceTest, PointsBeyondTheBorderMeasureToTheEdge) {
  const HeightSurface s(PlaneGrid(0, 0, 0), SurfaceOptions{});
  const SurfacePoint q = s.Closest(Eigen::Vector3d(s.max_x() + 0.3, 0, 0.4));
  EXPECT_NEAR(q.distance_m, 0.5, 1e-6);
  EXPECT_FALSE(s.Contains(s.max_x() + 0.3, 0));
  // A bounded search reports only that nothing lies within the bound.
  EXPECT_GT(s.Closest(Eigen::Vector3d(s.max_x() + 0.3, 0, 0.4), 0.2).distance_m, 0.2);
}

// The ring search must find what a scan of every triangle finds.
TEST(HeightSurfaceTest, RingSearchEqualsExhaustiveSearch) {
  HeightGrid g = testing::MakeGrid();
  // A coarser copy keeps the exhaustive scan quick.
  HeightGrid coarse;
  coarse.rows = coarse.cols = 31;
  coarse.origin_x_m = g.origin_x_m;
  coarse.origin_y_m = g.origin_y_m;
  coarse.spacing_m = 4 * g.spacing_m;
  for (int r = 0; r < coarse.rows; ++r) {
    for (int c = 0; c < coarse.cols; ++c) coarse.height_m.push_back(g.at(4 * r, 4 * c));
  }
  SurfaceOptions one;
  one.cell_subdivisions = 1;
  const HeightSurface s(coarse, one);
  // Exhaustive: the same triangles, one single-cell surface per grid cell.
  std::vector<HeightSurface> cells;
  for (int r = 0; r + 1 < coarse.rows; ++r) {
    for (int c = 0; c + 1 < coarse.cols; ++c) {
      HeightGrid cell;
      cell.rows = cell.cols = 2;
      cell.origin_x_m = coarse.origin_x_m + c * coarse.spacing_m;
      cell.origin_y_m = coarse.origin_y_m + r * coarse.spacing_m;
      cell.spacing_m = coarse.spacing_m;
      cell.height_m = {coarse.at(r, c), coarse.at(r, c + 1), coarse.at(r + 1, c),
                       coarse.at(r + 1, c + 1)};
      cells.emplace_back(cell, one);
    }
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-0.8, 0.8), z(-0.3, 0.3);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(xy(rng), xy(rng), z(rng));
    const SurfacePoint q = s.Closest(p);
    double best = std::numeric_limits<double>::infinity();
    for (const HeightSurface& cell : cells) best = std::min(best, cell.Closest(p).distance_m);
    EXPECT_NEAR(q.distance_m, best, 1e-12) << i;
    EXPECT_NEAR((p - q.point).norm(), q.distance_m, 1e-12);
  }
}

TEST(HeightSurfaceTest, SegmentBlockedByARidge) {
  HeightGrid g = PlaneGrid(0, 0, 0);
  for (int r = 0; r < g.rows; ++r) g.height_m[r * g.cols + 10] = 0.5f;  // ridge at x = 0
  const HeightSurface s(g, SurfaceOptions{});
  EXPECT_TRUE(s.SegmentBlocked({-0.8, 0, 0.2}, {0.8, 0, 0}, 0.01));
  EXPECT_FALSE(s.SegmentBlocked({-0.8, 0, 2.0}, {-0.5, 0, 0}, 0.01));
  EXPECT_FALSE(s.SegmentBlocked({0.8, 0, 0.2}, {0.5, 0, 0}, 0.01));
}

TEST(HeightSurfaceTest, RejectsBadOptions) {
  SurfaceOptions bad;
  bad.cell_subdivisions = 0;
  EXPECT_NE(bad.Check().message().find("cell_subdivisions = 0"), std::string::npos);
  EXPECT_THROW(HeightSurface(PlaneGrid(0, 0, 0), bad), InputError);
}

}  // namespace
}  // namespace reefmesh
