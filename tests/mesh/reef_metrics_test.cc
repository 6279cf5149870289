#include "mesh/reef_metrics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <sstream>

namespace reefmesh {
namespace {

struct Mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> faces;
};

// A (nx+1) x (ny+1) grid of points (s, t) with spacing `step`, each quad split along a random
// diagonal; `jitter` (fraction of step) moves the inner points, so triangles are irregular.
// `lift(s, t)` gives the 3D point.
template <typename Lift>
Mesh GridMesh(int nx, int ny, double step, double jitter, uint32_t seed, Lift lift) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> offset(-jitter * step, jitter * step);
  std::bernoulli_distribution diagonal(0.5);
  Mesh mesh;
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      const bool inner = i > 0 && i < nx && j > 0 && j < ny;
      const double s = i * step + (inner ? offset(rng) : 0.0);
      const double t = j * step + (inner ? offset(rng) : 0.0);
      mesh.vertices.push_back(lift(s, t));
    }
  }
  auto id = [nx](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      if (diagonal(rng)) {
        mesh.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
        mesh.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
      } else {
        mesh.faces.push_back({id(i, j), id(i + 1, j), id(i, j + 1)});
        mesh.faces.push_back({id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
      }
    }
  }
  return mesh;
}

// The world's z = 0 plane seen from cameras above it (at negative z): height = -z.
SeafloorPlane ZPlane() {
  SeafloorPlane plane;
  plane.origin = Eigen::Vector3d::Zero();
  plane.normal = -Eigen::Vector3d::UnitZ();
  plane.u_axis = Eigen::Vector3d::UnitX();
  plane.v_axis = plane.normal.cross(plane.u_axis);
  return plane;
}

double TriangleArea(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

TEST(ReefMetricsTest, FitRecoversTiltedPlaneNormal) {
  const Eigen::Matrix3d world_from_floor =
      (Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized()) *
       Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Vector3d offset(0.3, -0.2, 2.5);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coord(-2.0, 2.0);
  std::normal_distribution<double> noise(0.0, 0.002);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 500; ++i) {
    points.push_back(world_from_floor * Eigen::Vector3d(2 * coord(rng), coord(rng), noise(rng)) +
                     offset);
  }
  Eigen::Vector3d true_normal = world_from_floor.col(2);
  if (true_normal.z() > 0) true_normal = -true_normal;  // toward the cameras: -z of the world

  const SeafloorPlane plane = FitSeafloorPlane(points, -Eigen::Vector3d::UnitZ());
  EXPECT_GT(plane.normal.dot(true_normal), std::cos(0.2 * M_PI / 180));
  EXPECT_NEAR(plane.normal.norm(), 1.0, 1e-12);
  EXPECT_NEAR(plane.u_axis.dot(plane.normal), 0.0, 1e-12);
  EXPECT_NEAR(plane.v_axis.dot(plane.u_axis), 0.0, 1e-12);
  EXPECT_NEAR(plane.u_axis.cross(plane.v_axis).dot(plane.normal), 1.0, 1e-12);  // right-handed
  // u along the long side of the 8 m x 4 m patch.
  EXPECT_GT(std::abs(plane.u_axis.dot(world_from_floor.col(0))), 0.99);
  EXPECT_LT((plane.origin - offset).norm(), 0.2);
  // Asked to face the other way, the normal flips.
  EXPECT_LT(FitSeafloorPlane(points, Eigen::Vector3d::UnitZ()).normal.dot(true_normal), -0.99);
}

TEST(ReefMetricsTest, FitRejectsDegenerateInput) {
  const Eigen::Vector3d up = -Eigen::Vector3d::UnitZ();
  EXPECT_THROW(FitSeafloorPlane({{0, 0, 1}, {1, 0, 1}}, up), InputError);
  EXPECT_THROW(FitSeafloorPlane({{0, 0, 1}, {1, 0, 1}, {2, 0, 1}, {3, 0, 1}}, up), InputError);
  EXPECT_THROW(FitSeafloorPlane({{1, 1, 1}, {1, 1, 1}, {1, 1, 1}}, up), InputError);
  EXPECT_THROW(FitSeafloorPlane({{0, 0, 1}, {1, 0, 1}, {0, NAN, 1}}, up), InputError);
  EXPECT_THROW(FitSeafloorPlane({{0, 0, 1}, {1, 0, 1}, {0, 1, 1}}, Eigen::Vector3d::Zero()),
               InputError);
  EXPECT_NO_THROW(FitSeafloorPlane({{0, 0, 1}, {1, 0, 1}, {0, 1, 1}}, up));
}

TEST(ReefMetricsTest, FlatTiltedFloorHasRugosityOne) {
  const Eigen::Matrix3d world_from_floor =
      (Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.3, -1, 0.2).normalized()) *
       Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Vector3d offset(-1.0, 0.5, 3.0);
  const Mesh mesh = GridMesh(60, 40, 0.1, 0.3, 11, [&](double s, double t) {
    return Eigen::Vector3d(world_from_floor * Eigen::Vector3d(s, t, 0) + offset);
  });
  const SeafloorPlane plane = FitSeafloorPlane(mesh.vertices, -Eigen::Vector3d::UnitZ());
  const ReefMetrics m = ComputeReefMetrics(mesh.vertices, mesh.faces, plane, MetricsOptions{});

  EXPECT_NEAR(m.planar_area_m2, 6.0 * 4.0, 1e-9);
  EXPECT_NEAR(m.rugosity, 1.0, 0.01);
  EXPECT_NEAR(m.rugosity, 1.0, 1e-9);  // a plane is exactly flat, up to rounding
  EXPECT_NEAR(m.height_range_m, 0.0, 1e-9);
  EXPECT_NEAR(m.mean_slope_deg, 0.0, 1e-3);
  EXPECT_EQ(m.num_faces, 60 * 40 * 2);
  EXPECT_EQ(m.num_vertices, 61 * 41);
  ASSERT_GE(m.cells.size(), 24u);  // a 6 m x 4 m patch, not aligned with the grid
  double planar_sum = 0, surface_sum = 0;
  int64_t vertex_sum = 0;
  for (const CellMetrics& c : m.cells) {
    planar_sum += c.planar_area_m2;
    surface_sum += c.surface_area_m2;
    vertex_sum += c.num_vertices;
    if (c.planar_area_m2 > 0) {
      EXPECT_NEAR(c.rugosity, 1.0, 0.01) << "cell " << c.ix << "," << c.iy;
      EXPECT_NEAR(c.height_range_m, 0.0, 1e-9);
    }
    EXPECT_DOUBLE_EQ(c.u_min_m, c.ix * 1.0);
    EXPECT_DOUBLE_EQ(c.v_min_m, c.iy * 1.0);
  }
  EXPECT_NEAR(planar_sum, m.planar_area_m2, 1e-9);
  EXPECT_NEAR(surface_sum, m.surface_area_m2, 1e-9);
  EXPECT_EQ(vertex_sum, m.num_vertices);
}

// (1/L) * integral over one period of sqrt(1 + (A k cos(k x))^2), by the midpoint rule.
double AnalyticSineRugosity(double amplitude_m, double wavelength_m) {
  const double k = 2 * M_PI / wavelength_m;
  const int n = 200000;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double x = (i + 0.5) * wavelength_m / n;
    const double slope = amplitude_m * k * std::cos(k * x);
    sum += std::sqrt(1 + slope * slope);
  }
  return sum / n;
}

TEST(ReefMetricsTest, SinusoidalFloorMatchesAnalyticRugosity) {
  const double amplitude_m = 0.1, wavelength_m = 1.0;
  const double expected = AnalyticSineRugosity(amplitude_m, wavelength_m);
  ASSERT_GT(expected, 1.08);  // ~1.092: far enough from 1 that the test means something
  // 2 m x 1 m at 1 cm, irregular: z = A sin(2 pi x / L) with height = -z.
  const Mesh mesh = GridMesh(200, 100, 0.01, 0.2, 5, [&](double s, double t) {
    return Eigen::Vector3d(s, t, amplitude_m * std::sin(2 * M_PI * s / wavelength_m));
  });
  MetricsOptions options;
  options.cell_size_m = 0.5;  // half a wavelength: |cos| has that period, so each cell matches
  const ReefMetrics m = ComputeReefMetrics(mesh.vertices, mesh.faces, ZPlane(), options);
  EXPECT_NEAR(m.rugosity / expected, 1.0, 0.02);
  RecordProperty("analytic_rugosity", std::to_string(expected));
  RecordProperty("mesh_rugosity", std::to_string(m.rugosity));
  EXPECT_NEAR(m.planar_area_m2, 2.0, 1e-9);
  EXPECT_NEAR(m.height_range_m, 2 * amplitude_m, 1e-3);
  // 4 x 2 cells of 0.5 m with area; the vertices on the borders x = 2 and y = 0 (v = 0) fall in
  // cells of their own with no area.
  int with_area = 0;
  for (const CellMetrics& c : m.cells) {
    if (c.planar_area_m2 == 0) {
      EXPECT_GT(c.num_vertices, 0);
      continue;
    }
    ++with_area;
    EXPECT_NEAR(c.planar_area_m2, 0.25, 1e-9);
    EXPECT_NEAR(c.rugosity / expected, 1.0, 0.02) << "cell " << c.ix << "," << c.iy;
    EXPECT_NEAR(c.height_range_m, amplitude_m, 1e-3);  // half a wave: from 0 to a crest or trough
    // Mean slope: between 0 and the steepest, atan(A k) = 32 degrees.
    EXPECT_GT(c.mean_slope_deg, 10.0);
    EXPECT_LT(c.mean_slope_deg, std::atan(amplitude_m * 2 * M_PI / wavelength_m) * 180 / M_PI);
    EXPECT_NEAR(c.point_density_per_m2, c.num_vertices / 0.25, 1e-9);
  }
  EXPECT_EQ(with_area, 8);
}

TEST(ReefMetricsTest, TriangleAcrossFourCellsIsSplitExactly) {
  // Height = -z; the triangle is tilted, so surface > planar.
  const std::vector<Eigen::Vector3d> vertices = {
      {0.2, 0.3, 0.1}, {1.7, 0.4, 0.5}, {0.9, 1.8, -0.2}};
  const std::vector<std::array<int, 3>> faces = {{0, 1, 2}};
  const ReefMetrics m = ComputeReefMetrics(vertices, faces, ZPlane(), MetricsOptions{});
  const double surface = TriangleArea(vertices[0], vertices[1], vertices[2]);
  const Eigen::Vector3d flat[3] = {{0.2, 0.3, 0}, {1.7, 0.4, 0}, {0.9, 1.8, 0}};
  const double planar = TriangleArea(flat[0], flat[1], flat[2]);
  ASSERT_EQ(m.cells.size(), 4u);
  double surface_sum = 0, planar_sum = 0;
  for (const CellMetrics& c : m.cells) {
    EXPECT_GT(c.planar_area_m2, 0.01) << "cell " << c.ix << "," << c.iy;
    EXPECT_NEAR(c.rugosity, surface / planar, 1e-12);
    EXPECT_EQ(c.num_faces, 1);
    surface_sum += c.surface_area_m2;
    planar_sum += c.planar_area_m2;
  }
  EXPECT_NEAR(surface_sum, surface, 1e-12);
  EXPECT_NEAR(planar_sum, planar, 1e-12);
  EXPECT_NEAR(m.surface_area_m2, surface, 1e-12);

  // The piece in cell (0, 0), independently: count sample points of the cell in the triangle.
  auto inside = [&](double u, double v) {
    auto edge = [&](int i, int j) {
      return (flat[j].x() - flat[i].x()) * (v - flat[i].y()) -
             (flat[j].y() - flat[i].y()) * (u - flat[i].x());
    };
    const double e0 = edge(0, 1), e1 = edge(1, 2), e2 = edge(2, 0);
    return (e0 >= 0 && e1 >= 0 && e2 >= 0) || (e0 <= 0 && e1 <= 0 && e2 <= 0);
  };
  const int n = 1000;
  int hits = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) hits += inside((i + 0.5) / n, (j + 0.5) / n);
  }
  // v_axis = normal x u_axis = -y, so cell (0, 0) in (u, v) holds world y in (-1, 0]: none of
  // the triangle. The triangle's (x, y) in [0, 1)^2 is cell (ix 0, iy -1).
  const CellMetrics* c00 = nullptr;
  for (const CellMetrics& c : m.cells) {
    if (c.ix == 0 && c.iy == -1) c00 = &c;
  }
  ASSERT_NE(c00, nullptr);
  EXPECT_NEAR(c00->planar_area_m2, static_cast<double>(hits) / (n * n), 2e-3);
  // Heights in that piece against the samples' (height is linear on the triangle).
  const Eigen::Vector3d n3 = (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]);
  auto height = [&](double u, double v) {  // -z on the triangle's plane at (x, y) = (u, v)
    return (n3.x() * (u - vertices[0].x()) + n3.y() * (v - vertices[0].y())) / n3.z() -
           vertices[0].z();
  };
  double h_min = 1e9, h_max = -1e9;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double u = (i + 0.5) / n, v = (j + 0.5) / n;
      if (!inside(u, v)) continue;
      h_min = std::min(h_min, height(u, v));
      h_max = std::max(h_max, height(u, v));
    }
  }
  EXPECT_NEAR(c00->height_min_m, h_min, 2e-3);
  EXPECT_NEAR(c00->height_max_m, h_max, 2e-3);
  EXPECT_EQ(c00->num_vertices, 1);
}

TEST(ReefMetricsTest, VerticalFaceGoesToItsCentroidCell) {
  const std::vector<Eigen::Vector3d> vertices = {{0.2, 0.5, 0}, {0.6, 0.5, 0}, {0.4, 0.5, -1}};
  const ReefMetrics m = ComputeReefMetrics(vertices, {{0, 1, 2}}, ZPlane(), MetricsOptions{});
  EXPECT_EQ(m.num_vertical_faces, 1);
  EXPECT_NEAR(m.surface_area_m2, 0.2, 1e-12);
  EXPECT_EQ(m.planar_area_m2, 0.0);
  EXPECT_EQ(m.rugosity, 0.0);
  EXPECT_NEAR(m.mean_slope_deg, 90.0, 1e-9);
  ASSERT_EQ(m.cells.size(), 1u);
  EXPECT_NEAR(m.cells[0].surface_area_m2, 0.2, 1e-12);
  EXPECT_NEAR(m.cells[0].height_range_m, 1.0, 1e-12);
}

TEST(ReefMetricsTest, BadOptionsAndFacesNameTheProblem) {
  MetricsOptions o;
  o.cell_size_m = 0;
  EXPECT_NE(o.Check().message().find("cell_size_m = 0"), std::string::npos) << o.Check().message();
  o = MetricsOptions{};
  o.max_cells = 0;
  EXPECT_NE(o.Check().message().find("max_cells"), std::string::npos);
  EXPECT_TRUE(MetricsOptions{}.Check().ok());

  const std::vector<Eigen::Vector3d> vertices = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}};
  o = MetricsOptions{};
  o.cell_size_m = -1;
  try {
    ComputeReefMetrics(vertices, {{0, 1, 2}}, ZPlane(), o);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("metrics.cell_size_m = -1"), std::string::npos);
  }
  o.cell_size_m = 0.001;  // 1e8 cells over 10 m x 10 m
  try {
    ComputeReefMetrics(vertices, {{0, 1, 2}}, ZPlane(), o);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("max_cells"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ComputeReefMetrics(vertices, {{0, 1, 3}}, ZPlane(), MetricsOptions{}), InputError);
}

TEST(ReefMetricsTest, CsvAndJsonHaveOneRowPerCellAndTheTotals) {
  const Mesh mesh = GridMesh(20, 10, 0.1, 0.0, 1,
                             [](double s, double t) { return Eigen::Vector3d(s, t, 0.05 * s); });
  const ReefMetrics m = ComputeReefMetrics(mesh.vertices, mesh.faces, ZPlane(), MetricsOptions{});
  const std::string csv = ReefMetricsCsv(m);
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("ix,iy,u_min_m,v_min_m,surface_area_m2,planar_area_m2,rugosity,", 0), 0u);
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), 13) << line;
  }
  EXPECT_EQ(rows, static_cast<int>(m.cells.size()));
  const nlohmann::json j = ReefMetricsSummaryJson(m);
  EXPECT_DOUBLE_EQ(j.at("rugosity").get<double>(), m.rugosity);
  EXPECT_NEAR(m.rugosity, std::sqrt(1 + 0.05 * 0.05), 1e-9);
  EXPECT_EQ(j.at("num_faces").get<int64_t>(), 400);
  EXPECT_EQ(j.at("num_cells").get<size_t>(), m.cells.size());
  EXPECT_EQ(j.at("plane").at("normal").size(), 3u);
}

}  // namespace
}  // namespace reefmesh
