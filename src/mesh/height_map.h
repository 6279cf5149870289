#pragma once
// Fusion of a dive's 3D points into one seafloor surface of bounded density.
//
// The map is a height field over a plane fitted to the seafloor: points are binned into square
// cells of the plane, each cell keeps a weighted running mean of its samples (position, colour)
// and their height spread, and rejects samples far from its mean once it has enough support.
// Memory grows with the area mapped, not with the number of points. Cells that reach the
// confirmation weight become vertices of an incremental 2.5D Delaunay triangulation (CGAL, of the
// cells' plane positions at confirmation), so the mesh grows as pairs arrive and each update
// costs O(new cells log cells). CGAL stays in the .cc file.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "util/status.h"

namespace reefmesh {

struct FusionOptions {
  // Side of one map cell on the seafloor plane, metres (bounds the mesh density).
  double cell_size_m = 0.02;
  // A cell becomes a mesh vertex once its accepted samples weigh this much.
  double min_cell_weight = 1.0;
  // Samples a cell needs before it rejects outliers.
  int outlier_min_samples = 3;
  // A sample is rejected when its height is more than this many standard deviations from the
  // cell's mean...
  double outlier_sigmas = 3.0;
  // ...and more than this far from it, metres (noise floor, so tight cells do not reject noise).
  double outlier_min_m = 0.03;
  // Drop a mesh triangle whose longest 3D edge exceeds this many cell sizes (holes stay holes).
  double max_edge_cells = 6.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("cell_size_m", cell_size_m);
    v("min_cell_weight", min_cell_weight);
    v("outlier_min_samples", outlier_min_samples);
    v("outlier_sigmas", outlier_sigmas);
    v("outlier_min_m", outlier_min_m);
    v("max_edge_cells", max_edge_cells);
  }
};

// A triangle mesh in the world frame, metres; colours BGR.
struct FusedMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<cv::Vec3b> colors;
  std::vector<float> weights;  // accepted sample weight of each vertex's cell
  std::vector<std::array<int, 3>> faces;
};

struct FusionStats {
  int64_t samples_accepted = 0;
  int64_t samples_rejected = 0;  // outliers of their cell
  int64_t cells = 0;             // cells with any sample
  int64_t confirmed_cells = 0;   // mesh vertices
  size_t bytes = 0;              // memory of cells and triangulation (estimate)
};

class HeightMap {
 public:
  // world_from_plane maps plane coordinates (x, y on the seafloor plane, z = height along its
  // normal, towards the cameras) to the world. Throws InputError for options failing Check().
  HeightMap(const Eigen::Isometry3d& world_from_plane, const FusionOptions& options);
  ~HeightMap();
  HeightMap(HeightMap&&) noexcept;
  HeightMap& operator=(HeightMap&&) noexcept;

  // Adds one sample; returns false when it was rejected as an outlier of its cell. Non-finite
  // points are rejected.
  bool Add(const Eigen::Vector3d& point_in_world, const cv::Vec3b& color, double weight);

  // Inserts newly confirmed cells into the triangulation (cheap when nothing changed).
  void UpdateMesh();
  // The current mesh of confirmed cells (vertex positions are the cells' mean samples).
  FusedMesh Mesh() const;
  FusionStats Stats() const;
  const Eigen::Isometry3d& world_from_plane() const { return world_from_plane_; }

 private:
  struct Impl;
  Eigen::Isometry3d world_from_plane_;
  std::unique_ptr<Impl> impl_;
};

// Plane through points (least squares), as world_from_plane with z the normal pointing to the
// side of `toward_cameras` (a direction in the world). Throws InputError for fewer than 3 points.
Eigen::Isometry3d FitPlaneFrame(const std::vector<Eigen::Vector3d>& points_in_world,
                                const Eigen::Vector3d& toward_cameras);

}  // namespace reefmesh
