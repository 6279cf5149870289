#include "mesh/height_map.h"

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <unordered_map>

#include "util/check.h"

namespace reefmesh {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, Tds>;

struct Cell {
  double weight = 0;                              // accepted sample weight
  Eigen::Vector3d mean_in_plane = Eigen::Vector3d::Zero();  // weighted mean sample
  double height_m2 = 0;                           // weighted sum of squared height deviations
  Eigen::Vector3d color_sum = Eigen::Vector3d::Zero();  // weighted BGR
  int samples = 0;
  int vertex = -1;  // index among confirmed cells, -1 while unconfirmed
};

int64_t CellKey(int64_t ix, int64_t iy) { return (ix << 32) ^ (iy & 0xffffffffLL); }

}  // namespace

Status FusionOptions::Check() const {
  return FirstError({CheckPositive("cell_size_m", cell_size_m),
                     CheckPositive("min_cell_weight", min_cell_weight),
                     CheckAtLeast("outlier_min_samples", outlier_min_samples, 1),
                     CheckPositive("outlier_sigmas", outlier_sigmas),
                     CheckAtLeast("outlier_min_m", outlier_min_m, 0.0),
                     CheckPositive("max_edge_cells", max_edge_cells)});
}

struct HeightMap::Impl {
  FusionOptions options;
  std::unordered_map<int64_t, Cell> cells;
  std::vector<int64_t> confirmed;  // cell keys in confirmation order (vertex index)
  size_t inserted = 0;             // confirmed cells already in the triangulation
  Delaunay delaunay;
  int64_t accepted = 0, rejected = 0;
};

HeightMap::HeightMap(const Eigen::Isometry3d& world_from_plane, const FusionOptions& options)
    : world_from_plane_(world_from_plane), impl_(std::make_unique<Impl>()) {
  if (Status s = options.Check(); !s.ok()) throw InputError("fusion options: " + s.message());
  impl_->options = options;
}
HeightMap::~HeightMap() = default;
HeightMap::HeightMap(HeightMap&&) noexcept = default;
HeightMap& HeightMap::operator=(HeightMap&&) noexcept = default;

bool HeightMap::Add(const Eigen::Vector3d& point_in_world, const cv::Vec3b& color, double weight) {
  if (!point_in_world.allFinite() || !(weight > 0)) return false;
  const Eigen::Vector3d p = world_from_plane_.inverse() * point_in_world;
  const double cell = impl_->options.cell_size_m;
  const int64_t key = CellKey(static_cast<int64_t>(std::floor(p.x() / cell)),
                              static_cast<int64_t>(std::floor(p.y() / cell)));
  Cell& c = impl_->cells[key];
  const double deviation = p.z() - c.mean_in_plane.z();
  if (c.samples >= impl_->options.outlier_min_samples) {
    const double sigma = std::sqrt(c.height_m2 / c.weight);
    if (std::abs(deviation) > std::max(impl_->options.outlier_sigmas * sigma, impl_->options.outlier_min_m)) {
      ++impl_->rejected;
      return false;
    }
  }
  // Weighted Welford update of the mean and the height spread.
  const double total = c.weight + weight;
  c.mean_in_plane += (weight / total) * (p - c.mean_in_plane);
  c.height_m2 += weight * deviation * (p.z() - c.mean_in_plane.z());
  c.weight = total;
  c.color_sum += weight * Eigen::Vector3d(color[0], color[1], color[2]);
  ++c.samples;
  ++impl_->accepted;
  if (c.vertex < 0 && c.weight >= impl_->options.min_cell_weight) {
    c.vertex = static_cast<int>(impl_->confirmed.size());
    impl_->confirmed.push_back(key);
  }
  return true;
}

void HeightMap::UpdateMesh() {
  for (; impl_->inserted < impl_->confirmed.size(); ++impl_->inserted) {
    const Cell& c = impl_->cells.at(impl_->confirmed[impl_->inserted]);
    auto v = impl_->delaunay.insert(Kernel::Point_2(c.mean_in_plane.x(), c.mean_in_plane.y()));
    v->info() = c.vertex;
  }
}

FusedMesh HeightMap::Mesh() const {
  FusedMesh mesh;
  mesh.vertices.reserve(impl_->inserted);
  for (size_t i = 0; i < impl_->inserted; ++i) {
    const Cell& c = impl_->cells.at(impl_->confirmed[i]);
    mesh.vertices.push_back(world_from_plane_ * c.mean_in_plane);
    const Eigen::Vector3d bgr = c.color_sum / c.weight;
    mesh.colors.emplace_back(cv::saturate_cast<uchar>(bgr[0]), cv::saturate_cast<uchar>(bgr[1]),
                             cv::saturate_cast<uchar>(bgr[2]));
    mesh.weights.push_back(static_cast<float>(c.weight));
  }
  const double max_edge = impl_->options.max_edge_cells * impl_->options.cell_size_m;
  for (auto f = impl_->delaunay.finite_faces_begin(); f != impl_->delaunay.finite_faces_end(); ++f) {
    const std::array<int, 3> idx{f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()};
    double longest = 0;
    for (int k = 0; k < 3; ++k)
      longest = std::max(longest, (mesh.vertices[idx[k]] - mesh.vertices[idx[(k + 1) % 3]]).norm());
    if (longest > max_edge) continue;
    // CGAL gives counter-clockwise faces in the plane, i.e. normals along the plane's normal,
    // which points towards the cameras.
    mesh.faces.push_back(idx);
  }
  return mesh;
}

FusionStats HeightMap::Stats() const {
  FusionStats s;
  s.samples_accepted = impl_->accepted;
  s.samples_rejected = impl_->rejected;
  s.cells = static_cast<int64_t>(impl_->cells.size());
  s.confirmed_cells = static_cast<int64_t>(impl_->confirmed.size());
  // An unordered_map node holds the key, the cell and two pointers' worth of bookkeeping; a
  // triangulation vertex costs about 2 faces of 6 handles and 2 neighbour handles.
  s.bytes = impl_->cells.size() * (sizeof(int64_t) + sizeof(Cell) + 2 * sizeof(void*)) +
            impl_->confirmed.size() * (sizeof(int64_t) + sizeof(Delaunay::Vertex) + 2 * sizeof(Delaunay::Face));
  return s;
}

Eigen::Isometry3d FitPlaneFrame(const std::vector<Eigen::Vector3d>& points_in_world,
                                const Eigen::Vector3d& toward_cameras) {
  if (points_in_world.size() < 3) throw InputError("a seafloor plane needs at least 3 points");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points_in_world) mean += p;
  mean /= static_cast<double>(points_in_world.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points_in_world) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);  // smallest eigenvalue
  if (normal.dot(toward_cameras) < 0) normal = -normal;
  Eigen::Vector3d x_axis = eig.eigenvectors().col(2);  // largest spread
  x_axis = (x_axis - x_axis.dot(normal) * normal).normalized();
  Eigen::Isometry3d world_from_plane = Eigen::Isometry3d::Identity();
  world_from_plane.linear().col(0) = x_axis;
  world_from_plane.linear().col(1) = normal.cross(x_axis);
  world_from_plane.linear().col(2) = normal;
  world_from_plane.translation() = mean;
  return world_from_plane;
}

}  // namespace reefmesh
