#include "mesh/height_map.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <set>

#include "util/status.h"

namespace reefmesh {
namespace {

// A map plane slightly rotated against the world, so that plane <-> world transforms matter.
Eigen::Isometry3d TiltedPlaneFrame() {
  Eigen::Isometry3d world_from_plane = Eigen::Isometry3d::Identity();
  world_from_plane.linear() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
  world_from_plane.translation() = Eigen::Vector3d(0.4, -0.2, 2.0);
  return world_from_plane;
}

// A point at plane coordinates (x, y) on a floor that is itself tilted within the map plane
// (height 0.2 x - 0.1 y), plus `noise_m` of height noise.
Eigen::Vector3d FloorPoint(const Eigen::Isometry3d& world_from_plane, double x, double y,
                           double noise_m) {
  return world_from_plane * Eigen::Vector3d(x, y, 0.2 * x - 0.1 * y + noise_m);
}

// Distance of a world point to that floor.
double FloorDistance(const Eigen::Isometry3d& world_from_plane, const Eigen::Vector3d& p_world) {
  const Eigen::Vector3d p = world_from_plane.inverse() * p_world;
  const Eigen::Vector3d normal = Eigen::Vector3d(-0.2, 0.1, 1.0).normalized();
  return std::abs(normal.dot(p));
}

// `count` uniform samples of the floor over [x0, x1) x [y0, y1) of the plane.
void AddFloorSamples(HeightMap& map, double x0, double x1, double y0, double y1, int count,
                     double noise_sigma_m, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(x0, x1), uy(y0, y1);
  std::normal_distribution<double> noise(0.0, noise_sigma_m > 0 ? noise_sigma_m : 1.0);
  for (int i = 0; i < count; ++i) {
    const double x = ux(rng), y = uy(rng);
    const double n = noise_sigma_m > 0 ? noise(rng) : 0.0;
    map.Add(FloorPoint(map.world_from_plane(), x, y, n), cv::Vec3b(10, 20, 30), 1.0);
  }
}

TEST(HeightMapTest, TiltedFloorFusesIntoVerticesOnItAndAMesh) {
  const Eigen::Isometry3d frame = TiltedPlaneFrame();
  FusionOptions options;
  options.cell_size_m = 0.02;
  options.max_edge_cells = 3.0;
  HeightMap map(frame, options);
  // 0.4 m x 0.4 m at 2 cm cells: 400 cells, about 50 samples each with 2 mm height noise.
  AddFloorSamples(map, 0.0, 0.4, 0.0, 0.4, 20000, 0.002, 1);
  map.UpdateMesh();
  const FusedMesh mesh = map.Mesh();
  const FusionStats stats = map.Stats();
  EXPECT_EQ(stats.cells, 400);
  EXPECT_EQ(stats.confirmed_cells, 400);
  EXPECT_EQ(stats.samples_accepted + stats.samples_rejected, 20000);
  ASSERT_EQ(mesh.vertices.size(), 400u);
  double sum = 0, worst = 0;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const double d = FloorDistance(frame, v);
    sum += d;
    worst = std::max(worst, d);
  }
  // A cell's mean of ~50 samples with 2 mm noise lies within ~0.3 mm of the floor.
  EXPECT_LT(sum / mesh.vertices.size(), 0.0005);
  EXPECT_LT(worst, 0.001);
  for (const cv::Vec3b& c : mesh.colors) EXPECT_EQ(c, cv::Vec3b(10, 20, 30));
  // A 20 x 20 grid of vertices triangulates into about 2 * 19 * 19 = 722 faces.
  EXPECT_GT(mesh.faces.size(), 650u);
  EXPECT_LT(mesh.faces.size(), 800u);
  // Faces are counter-clockwise seen from the plane normal's side (towards the cameras).
  const Eigen::Vector3d up = frame.linear().col(2);
  for (const auto& f : mesh.faces) {
    for (int k : f) ASSERT_TRUE(k >= 0 && k < static_cast<int>(mesh.vertices.size()));
    const Eigen::Vector3d n = (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                                  .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    EXPECT_GT(n.dot(up), 0.0);
  }
}

TEST(HeightMapTest, CellCountIsBoundedByAreaNotBySamples) {
  const Eigen::Isometry3d frame = TiltedPlaneFrame();
  FusionOptions options;
  options.cell_size_m = 0.05;
  HeightMap few(frame, options), many(frame, options);
  // 0.5 m x 0.3 m / (5 cm)^2 = 60 cells.
  AddFloorSamples(few, 0.0, 0.5, 0.0, 0.3, 2000, 0.001, 2);
  AddFloorSamples(many, 0.0, 0.5, 0.0, 0.3, 100000, 0.001, 3);
  EXPECT_EQ(few.Stats().cells, 60);
  EXPECT_EQ(many.Stats().cells, 60);
  EXPECT_EQ(many.Stats().samples_accepted + many.Stats().samples_rejected, 100000);
  EXPECT_EQ(few.Stats().bytes, many.Stats().bytes);
  many.UpdateMesh();
  EXPECT_EQ(many.Mesh().vertices.size(), 60u);
}

TEST(HeightMapTest, OutlierFarFromAWellSupportedCellIsRejectedAndCounted) {
  const Eigen::Isometry3d frame = TiltedPlaneFrame();
  FusionOptions options;
  options.outlier_sigmas = 3.0;
  options.outlier_min_m = 0.01;
  HeightMap map(frame, options);
  // One cell (plane x, y in [0, 2 cm)) with 20 samples of 1 mm height noise.
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::uniform_real_distribution<double> u(0.001, 0.019);
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(map.Add(frame * Eigen::Vector3d(u(rng), u(rng), noise(rng)), {0, 0, 0}, 1.0));
  }
  map.UpdateMesh();
  const Eigen::Vector3d before = map.Mesh().vertices.at(0);
  // 10 cm above the cell: far beyond 3 sigma and the 1 cm noise floor.
  EXPECT_FALSE(map.Add(frame * Eigen::Vector3d(0.01, 0.01, 0.10), {255, 255, 255}, 5.0));
  // 4 mm off is within the noise floor: accepted.
  EXPECT_TRUE(map.Add(frame * Eigen::Vector3d(0.01, 0.01, 0.004), {0, 0, 0}, 1.0));
  EXPECT_FALSE(map.Add(Eigen::Vector3d(NAN, 0, 0), {0, 0, 0}, 1.0));
  const FusionStats stats = map.Stats();
  EXPECT_EQ(stats.samples_rejected, 1);  // the non-finite point is not an outlier of a cell
  EXPECT_EQ(stats.samples_accepted, 21);
  EXPECT_EQ(stats.cells, 1);
  map.UpdateMesh();
  const FusedMesh mesh = map.Mesh();
  ASSERT_EQ(mesh.vertices.size(), 1u);
  // The rejected sample did not move the vertex (the accepted 4 mm one moves it by ~0.2 mm).
  EXPECT_LT((mesh.vertices[0] - before).norm(), 0.0005);
  EXPECT_LT(mesh.colors[0][0], 5);
}

TEST(HeightMapTest, GapWiderThanMaxEdgeIsNotBridged) {
  const Eigen::Isometry3d frame = TiltedPlaneFrame();
  FusionOptions options;
  options.cell_size_m = 0.02;
  options.max_edge_cells = 3.0;  // faces up to 6 cm
  // Returns the faces joining the two patches [0, 20 cm) and [20 cm + gap, 40 cm + gap) in x.
  auto bridging_faces = [&](double gap_m) {
    HeightMap map(frame, options);
    AddFloorSamples(map, 0.0, 0.2, 0.0, 0.2, 4000, 0.0, 5);
    AddFloorSamples(map, 0.2 + gap_m, 0.4 + gap_m, 0.0, 0.2, 4000, 0.0, 6);
    map.UpdateMesh();
    const FusedMesh mesh = map.Mesh();
    EXPECT_EQ(mesh.vertices.size(), 200u);
    int bridging = 0, faces_left = 0, faces_right = 0;
    for (const auto& f : mesh.faces) {
      std::set<bool> sides;
      for (int k : f) sides.insert((frame.inverse() * mesh.vertices[k]).x() > 0.2);
      if (sides.size() == 2) {
        ++bridging;
      } else if (*sides.begin()) {
        ++faces_right;
      } else {
        ++faces_left;
      }
    }
    // Each 10 x 10 patch keeps its own ~2 * 9 * 9 faces.
    EXPECT_GT(faces_left, 140);
    EXPECT_GT(faces_right, 140);
    return bridging;
  };
  // 5 empty cells: neighbouring vertices 12 cm apart, beyond 6 cm.
  EXPECT_EQ(bridging_faces(0.10), 0);
  // 1 empty cell: 4 cm apart, so the gap is meshed (the limit is what keeps wide gaps open).
  EXPECT_GT(bridging_faces(0.02), 10);
}

TEST(HeightMapTest, FitPlaneFrameRecoversNormalAndOrientsIt) {
  const Eigen::Vector3d normal = Eigen::Vector3d(0.2, -0.1, 1.0).normalized();
  const Eigen::Vector3d u = normal.cross(Eigen::Vector3d::UnitX()).normalized();
  const Eigen::Vector3d v = normal.cross(u);
  const Eigen::Vector3d origin(0.3, 0.1, 2.0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> s(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 500; ++i)
    points.push_back(origin + s(rng) * u + 0.5 * s(rng) * v + noise(rng) * normal);
  for (const double sign : {1.0, -1.0}) {
    const Eigen::Isometry3d frame =
        FitPlaneFrame(points, sign * normal + Eigen::Vector3d(0.3, 0, 0));
    const Eigen::Matrix3d r = frame.linear();
    EXPECT_GT(r.col(2).dot(sign * normal), std::cos(0.1 * M_PI / 180)) << "sign " << sign;
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    EXPECT_LT(std::abs((frame.translation() - origin).dot(normal)), 0.001);
  }
  EXPECT_THROW(FitPlaneFrame({origin, origin + u}, normal), InputError);
}

TEST(HeightMapTest, BadOptionsNameTheKey) {
  auto message = [](FusionOptions o) -> std::string {
    try {
      HeightMap map(Eigen::Isometry3d::Identity(), o);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  FusionOptions o;
  o.cell_size_m = 0;
  EXPECT_NE(message(o).find("cell_size_m"), std::string::npos) << message(o);
  o = {};
  o.max_edge_cells = -1;
  EXPECT_NE(message(o).find("max_edge_cells"), std::string::npos) << message(o);
  o = {};
  o.outlier_min_samples = 0;
  EXPECT_NE(message(o).find("outlier_min_samples"), std::string::npos) << message(o);
  EXPECT_EQ(message(FusionOptions{}), "");
}

}  // namespace
}  // namespace reefmesh
