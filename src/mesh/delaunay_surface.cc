#include "mesh/delaunay_surface.h"

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "util/check.h"

namespace reefmesh {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, Tds>;

Eigen::Vector3d ToEigen(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }

}  // namespace

Status MeshOptions::Check() const {
  return FirstError({
      CheckAtLeast("max_edge_m", max_edge_m, 0.0),
      CheckAtLeast("max_edge_relative_to_depth", max_edge_relative_to_depth, 0.0),
      CheckPositive("max_view_angle_deg", max_view_angle_deg),
      CheckRange("max_view_angle_deg", max_view_angle_deg, 0.0, 90.0),
  });
}

SurfaceMesh BuildDelaunaySurface(const std::vector<cv::Point2d>& image_px,
                                 const std::vector<cv::Vec3d>& points_in_left,
                                 const std::vector<bool>& use, const MeshOptions& options) {
  options.Check().WithPrefix("mesh.").ThrowIfInvalid();
  if (image_px.size() != points_in_left.size() || (!use.empty() && use.size() != image_px.size())) {
    throw InputError("BuildDelaunaySurface: " + std::to_string(image_px.size()) +
                     " image positions, " + std::to_string(points_in_left.size()) + " points and " +
                     std::to_string(use.size()) + " flags; need one per point");
  }
  SurfaceMesh mesh;
  mesh.num_input_points = static_cast<int>(image_px.size());

  std::vector<std::pair<Kernel::Point_2, int>> sites;
  for (size_t i = 0; i < image_px.size(); ++i) {
    const cv::Vec3d& X = points_in_left[i];
    const bool finite = std::isfinite(image_px[i].x) && std::isfinite(image_px[i].y) &&
                        std::isfinite(X[0]) && std::isfinite(X[1]) && std::isfinite(X[2]);
    if ((use.empty() || use[i]) && finite && X[2] > 0) {
      sites.emplace_back(Kernel::Point_2(image_px[i].x, image_px[i].y), static_cast<int>(i));
    }
  }
  // Inserted in index order: of several points at one image position CGAL keeps the vertex
  // already present, i.e. the first point.
  Delaunay dt;
  Delaunay::Face_handle hint;
  for (const auto& [p, index] : sites) {
    const size_t before = dt.number_of_vertices();
    Delaunay::Vertex_handle v = dt.insert(p, hint);
    hint = v->face();
    if (dt.number_of_vertices() > before) {
      v->info() = index;
    } else {
      ++mesh.num_duplicate_points;
    }
  }
  mesh.num_used_points = static_cast<int>(dt.number_of_vertices());

  const double cos_max = std::cos(options.max_view_angle_deg * M_PI / 180.0);
  for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) {
    ++mesh.num_delaunay_triangles;
    std::array<int, 3> tri = {f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()};
    const Eigen::Vector3d a = ToEigen(points_in_left[tri[0]]);
    const Eigen::Vector3d b = ToEigen(points_in_left[tri[1]]);
    const Eigen::Vector3d c = ToEigen(points_in_left[tri[2]]);
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    if (options.max_edge_m > 0 && longest > options.max_edge_m) {
      ++mesh.dropped_long_edge;
      continue;
    }
    const double mean_depth = (a.z() + b.z() + c.z()) / 3.0;
    if (options.max_edge_relative_to_depth > 0 &&
        longest > options.max_edge_relative_to_depth * mean_depth) {
      ++mesh.dropped_relative_edge;
      continue;
    }
    Eigen::Vector3d normal = (b - a).cross(c - a);
    const Eigen::Vector3d ray = (a + b + c) / 3.0;
    const double denom = normal.norm() * ray.norm();
    // |cos| because the orientation is fixed below; a zero normal is a degenerate triangle.
    if (!(denom > 0) || std::abs(normal.dot(ray)) / denom < cos_max) {
      ++mesh.dropped_steep;
      continue;
    }
    // Face the camera: the normal points against the viewing ray.
    if (normal.dot(ray) > 0) std::swap(tri[1], tri[2]);
    mesh.faces.push_back(tri);
  }
  return mesh;
}

SurfaceMesh BuildDelaunaySurface(const std::vector<cv::Point2d>& left_px,
                                 const TriangulationResult& triangulation,
                                 const MeshOptions& options) {
  if (left_px.size() != triangulation.points.size()) {
    throw InputError("BuildDelaunaySurface: " + std::to_string(left_px.size()) +
                     " image positions for " + std::to_string(triangulation.points.size()) +
                     " triangulated points");
  }
  std::vector<cv::Vec3d> points(left_px.size());
  std::vector<bool> use(left_px.size());
  for (size_t i = 0; i < left_px.size(); ++i) {
    points[i] = triangulation.points[i].point_in_left;
    use[i] = triangulation.points[i].status == PointStatus::kValid;
  }
  return BuildDelaunaySurface(left_px, points, use, options);
}

}  // namespace reefmesh
