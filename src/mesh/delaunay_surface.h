#pragma once
// 2.5D surface of a stereo point cloud: 2D Delaunay triangulation of the points' left-image
// positions, lifted to their 3D positions (the paper's Delaunay surface).
//
// A view-based triangulation connects points that are neighbours in the image even when they lie
// on different surfaces (foreground edge and background), so triangles are dropped when their
// longest 3D edge is too long, absolutely or relative to depth, or when they are seen almost
// edge-on (steep against the viewing ray). CGAL stays inside the .cc file.

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "geometry/triangulation.h"
#include "util/status.h"

namespace reefmesh {

struct MeshOptions {
  // Drop a triangle whose longest 3D edge exceeds this, metres; 0 disables.
  double max_edge_m = 0.0;
  // Drop a triangle whose longest 3D edge exceeds this fraction of its mean vertex depth; 0
  // disables.
  double max_edge_relative_to_depth = 0.1;
  // Drop a triangle whose normal makes more than this angle with the ray from the left camera to
  // its centroid, degrees in (0, 90]; 90 disables (degenerate triangles are still dropped).
  double max_view_angle_deg = 80.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("max_edge_m", max_edge_m);
    v("max_edge_relative_to_depth", max_edge_relative_to_depth);
    v("max_view_angle_deg", max_view_angle_deg);
  }
};

struct SurfaceMesh {
  // Triangles as indices into the input points, oriented with normals facing the left camera.
  std::vector<std::array<int, 3>> faces;
  int num_input_points = 0;
  int num_used_points = 0;       // vertices of the Delaunay triangulation
  int num_duplicate_points = 0;  // same image position as an earlier point (first one kept)
  int num_delaunay_triangles = 0;
  // Dropped triangles per reason, checked in this order.
  int dropped_long_edge = 0;      // max_edge_m
  int dropped_relative_edge = 0;  // max_edge_relative_to_depth
  int dropped_steep = 0;          // max_view_angle_deg, or degenerate
};

// Meshes the points with `use[i]` true (all when `use` is empty; points with non-finite
// coordinates or non-positive depth are never used). image_px are the points' left-image
// positions, points_in_left their 3D positions (metres, left camera frame). Throws InputError for
// unequal lengths or options that fail Check().
SurfaceMesh BuildDelaunaySurface(const std::vector<cv::Point2d>& image_px,
                                 const std::vector<cv::Vec3d>& points_in_left,
                                 const std::vector<bool>& use, const MeshOptions& options);

// Meshes the kValid points of a triangulation whose left-image positions are left_px.
SurfaceMesh BuildDelaunaySurface(const std::vector<cv::Point2d>& left_px,
                                 const TriangulationResult& triangulation,
                                 const MeshOptions& options);

}  // namespace reefmesh
