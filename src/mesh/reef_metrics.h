#pragma once
// Reef structure metrics of a seafloor mesh on a grid of square cells on the fitted seafloor
// plane: 3D surface area, planar (projected) area, rugosity = surface / planar, height range,
// mean slope and point density, per cell and for the whole mesh.
//
// Triangles that cross cell borders are clipped to each cell exactly (Sutherland-Hodgman on the
// projected triangle); the 3D area of a clipped piece is its projected area times the triangle's
// area ratio (constant over a planar triangle), so per-cell areas are exact sums. Definitions and
// measured test figures: docs/metrics.md.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {

// A plane fitted to the seafloor, in the world frame (metres). (u_axis, v_axis, normal) is a
// right-handed orthonormal basis; plane coordinates of a point p are u = (p - origin).u_axis,
// v = (p - origin).v_axis and its height h = (p - origin).normal.
struct SeafloorPlane {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();    // centroid of the fitted points
  Eigen::Vector3d normal = -Eigen::Vector3d::UnitZ();  // unit, from the floor toward the cameras
  Eigen::Vector3d u_axis = Eigen::Vector3d::UnitX();   // unit, the points' main direction
  Eigen::Vector3d v_axis = -Eigen::Vector3d::UnitY();  // unit, normal x u_axis
  // Plane coordinates (u, v, height) of a world point.
  Eigen::Vector3d ToPlane(const Eigen::Vector3d& point_in_world) const;
};

// Least-squares (PCA) plane through the points: normal along the smallest principal direction,
// oriented to have a positive dot product with toward_cameras (e.g. the mean camera centre minus
// the points' centroid, or -z of the world); u_axis along the largest principal direction with a
// non-negative world-x component, v_axis = normal x u_axis. Throws InputError for fewer than 3
// points, non-finite points, collinear or coincident points, or a zero toward_cameras.
SeafloorPlane FitSeafloorPlane(const std::vector<Eigen::Vector3d>& points,
                               const Eigen::Vector3d& toward_cameras);

struct MetricsOptions {
  // Side of the square grid cells on the seafloor plane, metres; the grid is anchored at the
  // plane origin (cell ix covers u in [ix * cell_size_m, (ix + 1) * cell_size_m)).
  double cell_size_m = 1.0;
  // Refuse (InputError) grids whose bounding box over the mesh has more cells than this: a cell
  // size far too small for the mapped area.
  int64_t max_cells = 1000000;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("cell_size_m", cell_size_m);
    v("max_cells", max_cells);
  }
};

struct CellMetrics {
  int64_t ix = 0, iy = 0;           // cell index along u_axis, v_axis
  double u_min_m = 0, v_min_m = 0;  // cell corner in plane coordinates
  double surface_area_m2 = 0;       // 3D area of the mesh inside the cell
  double planar_area_m2 = 0;        // its projection on the plane
  double rugosity = 0;              // surface / planar; 0 when planar area is 0
  double height_min_m = 0, height_max_m = 0, height_range_m = 0;  // of the surface in the cell
  double mean_slope_deg = 0;        // surface-area-weighted triangle slope against the plane
  double point_density_per_m2 = 0;  // vertices in the cell per planar m2; 0 without area
  int64_t num_vertices = 0;         // vertices whose projection falls in the cell
  int64_t num_faces = 0;            // triangles with a piece of positive area in the cell
};

struct ReefMetrics {
  SeafloorPlane plane;
  double cell_size_m = 0;
  std::vector<CellMetrics> cells;  // cells with surface or vertices, ordered by (iy, ix)
  // Whole mesh.
  double surface_area_m2 = 0;
  double planar_area_m2 = 0;
  double rugosity = 0;                                            // surface / planar
  double height_min_m = 0, height_max_m = 0, height_range_m = 0;  // over vertices used by faces
  double mean_slope_deg = 0;                                      // surface-area weighted
  int64_t num_vertices = 0;                                       // all input vertices
  int64_t num_faces = 0;                                          // all input faces
  // Faces with (numerically) zero planar area, e.g. vertical: their surface area is counted in
  // the cell of their centroid.
  int64_t num_vertical_faces = 0;
};

// Metrics of the mesh on the grid of `options` over `plane`. Throws InputError for a face index
// out of range, a non-finite vertex used by a face, or options that fail Check().
ReefMetrics ComputeReefMetrics(const std::vector<Eigen::Vector3d>& vertices,
                               const std::vector<std::array<int, 3>>& faces,
                               const SeafloorPlane& plane, const MetricsOptions& options);

// metrics.csv: a header line and one row per cell with the CellMetrics fields.
std::string ReefMetricsCsv(const ReefMetrics& metrics);

// Whole-mesh summary for run.json: totals, cell size and count, the plane.
nlohmann::json ReefMetricsSummaryJson(const ReefMetrics& metrics);

}  // namespace reefmesh
