#include "mesh/delaunay_surface.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace reefmesh {
namespace {

constexpr double kFocalPx = 500, kCx = 320, kCy = 240;

cv::Point2d Project(const cv::Vec3d& X) {
  return {kFocalPx * X[0] / X[2] + kCx, kFocalPx * X[1] / X[2] + kCy};
}

// An n x n grid of points on the plane z = depth, spacing `step` metres.
void Grid(int n, double step, double depth, std::vector<cv::Point2d>* px,
          std::vector<cv::Vec3d>* points) {
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      // Co-circular cells make either diagonal Delaunay; the count is the same either way.
      const cv::Vec3d X(step * c, step * r, depth);
      points->push_back(X);
      px->push_back(Project(X));
    }
  }
}

TEST(DelaunaySurfaceTest, PlanarGridGivesTwoTrianglesPerCell) {
  std::vector<cv::Point2d> px;
  std::vector<cv::Vec3d> points;
  Grid(10, 0.05, 2.0, &px, &points);
  const SurfaceMesh mesh = BuildDelaunaySurface(px, points, {}, MeshOptions{});
  EXPECT_EQ(mesh.num_used_points, 100);
  EXPECT_EQ(mesh.num_delaunay_triangles, 2 * 9 * 9);
  EXPECT_EQ(mesh.faces.size(), 2u * 9 * 9);
  EXPECT_EQ(mesh.dropped_long_edge + mesh.dropped_relative_edge + mesh.dropped_steep, 0);
  for (const auto& f : mesh.faces) {
    // Normals face the camera (against the viewing ray, i.e. towards -z here).
    const cv::Vec3d n = (points[f[1]] - points[f[0]]).cross(points[f[2]] - points[f[0]]);
    EXPECT_LT(n[2], 0);
  }
}

TEST(DelaunaySurfaceTest, DropsLongAndSteepTriangles) {
  // Three points of a near plane and one far behind: the triangle joining them is long.
  std::vector<cv::Vec3d> points = {{0, 0, 2}, {0.1, 0, 2}, {0, 0.1, 2}, {0.36, 0.3, 6}};
  std::vector<cv::Point2d> px;
  for (const auto& X : points) px.push_back(Project(X));
  MeshOptions o;
  o.max_view_angle_deg = 90;
  SurfaceMesh mesh = BuildDelaunaySurface(px, points, {}, o);
  ASSERT_EQ(mesh.num_delaunay_triangles, 2);
  EXPECT_EQ(mesh.dropped_relative_edge, 1);
  ASSERT_EQ(mesh.faces.size(), 1u);
  std::array<int, 3> kept = mesh.faces[0];
  std::sort(kept.begin(), kept.end());
  EXPECT_EQ(kept, (std::array<int, 3>{0, 1, 2}));  // the near triangle
  o.max_edge_relative_to_depth = 0;
  o.max_edge_m = 1.0;
  mesh = BuildDelaunaySurface(px, points, {}, o);
  EXPECT_EQ(mesh.dropped_long_edge, 1);
  EXPECT_EQ(mesh.faces.size(), 1u);

  // A small triangle almost parallel to the viewing ray: the far vertex is only slightly deeper
  // in the image but far along the ray.
  std::vector<cv::Vec3d> steep = {{0, 0, 2}, {0.02, 0, 2}, {0.0, 0.0021, 2.2}};
  std::vector<cv::Point2d> steep_px;
  for (const auto& X : steep) steep_px.push_back(Project(X));
  MeshOptions s;
  s.max_edge_relative_to_depth = 0;
  s.max_view_angle_deg = 80;
  mesh = BuildDelaunaySurface(steep_px, steep, {}, s);
  EXPECT_EQ(mesh.dropped_steep, 1);
  EXPECT_TRUE(mesh.faces.empty());
  s.max_view_angle_deg = 90;
  mesh = BuildDelaunaySurface(steep_px, steep, {}, s);
  EXPECT_EQ(mesh.faces.size(), 1u);
}

TEST(DelaunaySurfaceTest, UsesOnlyValidPointsAndSkipsDuplicates) {
  std::vector<cv::Point2d> px;
  std::vector<cv::Vec3d> points;
  Grid(5, 0.05, 2.0, &px, &points);
  TriangulationResult t;
  for (const auto& X : points) t.points.push_back({X, 0.1, 2.0, PointStatus::kValid});
  t.points[12].status = PointStatus::kHighReprojError;  // the centre point
  px.push_back(px[0]);  // a second point at the first one's image position
  t.points.push_back({points[0] + cv::Vec3d(0, 0, 0.01), 0.1, 2.0, PointStatus::kValid});
  const SurfaceMesh mesh = BuildDelaunaySurface(px, t, MeshOptions{});
  EXPECT_EQ(mesh.num_input_points, 26);
  EXPECT_EQ(mesh.num_used_points, 24);
  EXPECT_EQ(mesh.num_duplicate_points, 1);
  for (const auto& f : mesh.faces) {
    for (int v : f) {
      EXPECT_NE(v, 12);
      EXPECT_NE(v, 25);
    }
  }
  // 24 points, convex hull of 16: 2 * 24 - 2 - 16 = 30 triangles.
  EXPECT_EQ(mesh.num_delaunay_triangles, 30);
}

TEST(DelaunaySurfaceTest, RejectsBadInput) {
  EXPECT_THROW(BuildDelaunaySurface({{1, 2}}, {}, {}, MeshOptions{}), InputError);
  MeshOptions o;
  o.max_view_angle_deg = 120;
  EXPECT_NE(o.Check().message().find("max_view_angle_deg = 120"), std::string::npos);
  EXPECT_THROW(BuildDelaunaySurface({}, {}, {}, o), InputError);
}

}  // namespace
}  // namespace reefmesh
