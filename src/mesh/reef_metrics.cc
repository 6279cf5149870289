#include "mesh/reef_metrics.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <utility>

#include "util/check.h"

namespace reefmesh {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

bool AllFinite(const Eigen::Vector3d& p) { return p.allFinite(); }

// A point of a clipped polygon: plane coordinates u, v and the surface height there.
struct ClipPoint {
  double u, v, h;
};

ClipPoint Lerp(const ClipPoint& a, const ClipPoint& b, double t) {
  return {a.u + t * (b.u - a.u), a.v + t * (b.v - a.v), a.h + t * (b.h - a.h)};
}

// Keeps the part of the convex polygon `in` with sign * (coordinate - bound) >= 0, where the
// coordinate is u (axis 0) or v (axis 1). Heights are linear over a triangle, so interpolating
// them along the cut edges is exact.
void ClipHalfPlane(const std::vector<ClipPoint>& in, int axis, double bound, double sign,
                   std::vector<ClipPoint>* out) {
  out->clear();
  const size_t n = in.size();
  for (size_t i = 0; i < n; ++i) {
    const ClipPoint& a = in[i];
    const ClipPoint& b = in[(i + 1) % n];
    const double da = sign * ((axis == 0 ? a.u : a.v) - bound);
    const double db = sign * ((axis == 0 ? b.u : b.v) - bound);
    if (da >= 0) out->push_back(a);
    if ((da >= 0) != (db >= 0)) {
      ClipPoint c = Lerp(a, b, da / (da - db));
      // Put the cut point exactly on the border so that neighbouring cells share it.
      (axis == 0 ? c.u : c.v) = bound;
      out->push_back(c);
    }
  }
}

double PolygonArea(const std::vector<ClipPoint>& poly) {
  double twice = 0;
  for (size_t i = 0; i < poly.size(); ++i) {
    const ClipPoint& a = poly[i];
    const ClipPoint& b = poly[(i + 1) % poly.size()];
    twice += a.u * b.v - b.u * a.v;
  }
  return 0.5 * std::abs(twice);
}

struct CellAccumulator {
  double surface_area_m2 = 0;
  double planar_area_m2 = 0;
  double slope_times_area = 0;
  double height_min_m = std::numeric_limits<double>::infinity();
  double height_max_m = -std::numeric_limits<double>::infinity();
  int64_t num_vertices = 0;
  int64_t num_faces = 0;

  void AddHeight(double h) {
    height_min_m = std::min(height_min_m, h);
    height_max_m = std::max(height_max_m, h);
  }
};

using CellKey = std::pair<int64_t, int64_t>;  // (iy, ix): the map's order is the CSV's row order

int64_t CellIndex(double coordinate, double cell_size_m) {
  return static_cast<int64_t>(std::floor(coordinate / cell_size_m));
}

}  // namespace

Eigen::Vector3d SeafloorPlane::ToPlane(const Eigen::Vector3d& point_in_world) const {
  const Eigen::Vector3d d = point_in_world - origin;
  return {d.dot(u_axis), d.dot(v_axis), d.dot(normal)};
}

SeafloorPlane FitSeafloorPlane(const std::vector<Eigen::Vector3d>& points,
                               const Eigen::Vector3d& toward_cameras) {
  if (points.size() < 3) {
    throw InputError("FitSeafloorPlane: " + std::to_string(points.size()) +
                     " points; need at least 3");
  }
  if (!toward_cameras.allFinite() || toward_cameras.norm() == 0) {
    throw InputError("FitSeafloorPlane: toward_cameras must be a finite non-zero vector");
  }
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < points.size(); ++i) {
    if (!AllFinite(points[i])) {
      throw InputError("FitSeafloorPlane: point " + std::to_string(i) + " is not finite");
    }
    centroid += points[i];
  }
  centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d d = p - centroid;
    scatter += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const Eigen::Vector3d lambda = eig.eigenvalues();  // ascending
  if (!(lambda(2) > 0) || lambda(1) <= 1e-12 * lambda(2)) {
    throw InputError("FitSeafloorPlane: the " + std::to_string(points.size()) +
                     " points are coincident or collinear; no plane");
  }
  SeafloorPlane plane;
  plane.origin = centroid;
  plane.normal = eig.eigenvectors().col(0).normalized();
  const double toward = plane.normal.dot(toward_cameras.normalized());
  if (std::abs(toward) < 1e-9) {
    throw InputError("FitSeafloorPlane: toward_cameras lies in the fitted plane");
  }
  if (toward < 0) plane.normal = -plane.normal;
  plane.u_axis = eig.eigenvectors().col(2).normalized();
  // Deterministic sign: along world x where possible, else along world y.
  if (plane.u_axis.x() < 0 || (plane.u_axis.x() == 0 && plane.u_axis.y() < 0)) {
    plane.u_axis = -plane.u_axis;
  }
  plane.v_axis = plane.normal.cross(plane.u_axis).normalized();
  return plane;
}

Status MetricsOptions::Check() const {
  return FirstError({
      CheckPositive("cell_size_m", cell_size_m),
      CheckPositive("max_cells", max_cells),
  });
}

ReefMetrics ComputeReefMetrics(const std::vector<Eigen::Vector3d>& vertices,
                               const std::vector<std::array<int, 3>>& faces,
                               const SeafloorPlane& plane, const MetricsOptions& options) {
  options.Check().WithPrefix("metrics.").ThrowIfInvalid();
  const double cell = options.cell_size_m;
  const int num_vertices = static_cast<int>(vertices.size());

  ReefMetrics result;
  result.plane = plane;
  result.cell_size_m = cell;
  result.num_vertices = num_vertices;
  result.num_faces = static_cast<int64_t>(faces.size());

  std::vector<bool> used(vertices.size(), false);
  for (size_t f = 0; f < faces.size(); ++f) {
    for (int k : faces[f]) {
      if (k < 0 || k >= num_vertices) {
        throw InputError("ComputeReefMetrics: face " + std::to_string(f) + " has vertex index " +
                         std::to_string(k) + "; there are " + std::to_string(num_vertices) +
                         " vertices");
      }
      if (!AllFinite(vertices[k])) {
        throw InputError("ComputeReefMetrics: vertex " + std::to_string(k) + " of face " +
                         std::to_string(f) + " is not finite");
      }
      used[k] = true;
    }
  }

  // Plane coordinates once per vertex; areas and angles are the world's (orthonormal basis).
  std::vector<Eigen::Vector3d> uvh(vertices.size());
  double u_lo = std::numeric_limits<double>::infinity(), u_hi = -u_lo, v_lo = u_lo, v_hi = -u_lo;
  double h_lo = u_lo, h_hi = -u_lo;
  for (int i = 0; i < num_vertices; ++i) {
    if (!AllFinite(vertices[i])) continue;  // unused by faces (checked above); not counted
    uvh[i] = plane.ToPlane(vertices[i]);
    u_lo = std::min(u_lo, uvh[i].x());
    u_hi = std::max(u_hi, uvh[i].x());
    v_lo = std::min(v_lo, uvh[i].y());
    v_hi = std::max(v_hi, uvh[i].y());
    if (used[i]) {
      h_lo = std::min(h_lo, uvh[i].z());
      h_hi = std::max(h_hi, uvh[i].z());
    }
  }
  if (u_lo <= u_hi) {
    const double nx = std::floor(u_hi / cell) - std::floor(u_lo / cell) + 1;
    const double ny = std::floor(v_hi / cell) - std::floor(v_lo / cell) + 1;
    if (nx * ny > static_cast<double>(options.max_cells)) {
      throw InputError("metrics.cell_size_m = " + FormatValue(cell) + " gives a grid of " +
                       FormatValue(nx) + " x " + FormatValue(ny) + " cells over the mesh; more " +
                       "than metrics.max_cells = " + FormatValue(options.max_cells));
    }
  }

  std::map<CellKey, CellAccumulator> cells;
  for (int i = 0; i < num_vertices; ++i) {
    if (!AllFinite(vertices[i])) continue;
    CellAccumulator& c = cells[{CellIndex(uvh[i].y(), cell), CellIndex(uvh[i].x(), cell)}];
    ++c.num_vertices;
    c.AddHeight(uvh[i].z());
  }

  double total_slope_times_area = 0;
  std::vector<ClipPoint> poly, tmp;
  for (const auto& face : faces) {
    const Eigen::Vector3d& a = uvh[face[0]];
    const Eigen::Vector3d& b = uvh[face[1]];
    const Eigen::Vector3d& c = uvh[face[2]];
    const Eigen::Vector3d cross = (b - a).cross(c - a);
    const double surface_m2 = 0.5 * cross.norm();
    if (surface_m2 == 0) continue;  // degenerate: no area anywhere
    const double planar_m2 = 0.5 * std::abs(cross.z());
    const double slope_deg =
        std::acos(std::min(1.0, std::abs(cross.z()) / cross.norm())) * kRadToDeg;
    result.surface_area_m2 += surface_m2;
    result.planar_area_m2 += planar_m2;
    total_slope_times_area += slope_deg * surface_m2;

    const double u_min = std::min({a.x(), b.x(), c.x()}), u_max = std::max({a.x(), b.x(), c.x()});
    const double v_min = std::min({a.y(), b.y(), c.y()}), v_max = std::max({a.y(), b.y(), c.y()});
    const int64_t ix0 = CellIndex(u_min, cell), ix1 = CellIndex(u_max, cell);
    const int64_t iy0 = CellIndex(v_min, cell), iy1 = CellIndex(v_max, cell);

    if (planar_m2 <= 1e-9 * surface_m2) {
      // Seen edge-on from above: no planar area to split, so the whole piece goes to the cell
      // of the centroid.
      ++result.num_vertical_faces;
      const Eigen::Vector3d centroid = (a + b + c) / 3.0;
      CellAccumulator& acc = cells[{CellIndex(centroid.y(), cell), CellIndex(centroid.x(), cell)}];
      acc.surface_area_m2 += surface_m2;
      acc.planar_area_m2 += planar_m2;
      acc.slope_times_area += slope_deg * surface_m2;
      ++acc.num_faces;
      for (const Eigen::Vector3d* p : {&a, &b, &c}) acc.AddHeight(p->z());
      continue;
    }
    if (ix0 == ix1 && iy0 == iy1) {  // the common case: inside one cell
      CellAccumulator& acc = cells[{iy0, ix0}];
      acc.surface_area_m2 += surface_m2;
      acc.planar_area_m2 += planar_m2;
      acc.slope_times_area += slope_deg * surface_m2;
      ++acc.num_faces;
      for (const Eigen::Vector3d* p : {&a, &b, &c}) acc.AddHeight(p->z());
      continue;
    }
    // Surface area per unit planar area, the same everywhere on the triangle.
    const double area_ratio = surface_m2 / planar_m2;
    const std::vector<ClipPoint> triangle = {
        {a.x(), a.y(), a.z()}, {b.x(), b.y(), b.z()}, {c.x(), c.y(), c.z()}};
    for (int64_t iy = iy0; iy <= iy1; ++iy) {
      for (int64_t ix = ix0; ix <= ix1; ++ix) {
        const double cu0 = ix * cell, cu1 = (ix + 1) * cell;
        const double cv0 = iy * cell, cv1 = (iy + 1) * cell;
        poly = triangle;
        ClipHalfPlane(poly, 0, cu0, +1, &tmp);
        ClipHalfPlane(tmp, 0, cu1, -1, &poly);
        ClipHalfPlane(poly, 1, cv0, +1, &tmp);
        ClipHalfPlane(tmp, 1, cv1, -1, &poly);
        if (poly.size() < 3) continue;
        const double piece_planar_m2 = PolygonArea(poly);
        if (piece_planar_m2 <= 0) continue;
        CellAccumulator& acc = cells[{iy, ix}];
        acc.planar_area_m2 += piece_planar_m2;
        acc.surface_area_m2 += piece_planar_m2 * area_ratio;
        acc.slope_times_area += slope_deg * piece_planar_m2 * area_ratio;
        ++acc.num_faces;
        for (const ClipPoint& p : poly) acc.AddHeight(p.h);
      }
    }
  }

  result.rugosity =
      result.planar_area_m2 > 0 ? result.surface_area_m2 / result.planar_area_m2 : 0.0;
  result.mean_slope_deg =
      result.surface_area_m2 > 0 ? total_slope_times_area / result.surface_area_m2 : 0.0;
  if (h_lo <= h_hi) {
    result.height_min_m = h_lo;
    result.height_max_m = h_hi;
    result.height_range_m = h_hi - h_lo;
  }

  result.cells.reserve(cells.size());
  for (const auto& [key, acc] : cells) {
    CellMetrics m;
    m.iy = key.first;
    m.ix = key.second;
    m.u_min_m = m.ix * cell;
    m.v_min_m = m.iy * cell;
    m.surface_area_m2 = acc.surface_area_m2;
    m.planar_area_m2 = acc.planar_area_m2;
    m.rugosity = acc.planar_area_m2 > 0 ? acc.surface_area_m2 / acc.planar_area_m2 : 0.0;
    if (acc.height_min_m <= acc.height_max_m) {
      m.height_min_m = acc.height_min_m;
      m.height_max_m = acc.height_max_m;
      m.height_range_m = acc.height_max_m - acc.height_min_m;
    }
    m.mean_slope_deg = acc.surface_area_m2 > 0 ? acc.slope_times_area / acc.surface_area_m2 : 0.0;
    m.num_vertices = acc.num_vertices;
    m.num_faces = acc.num_faces;
    m.point_density_per_m2 = acc.planar_area_m2 > 0 ? acc.num_vertices / acc.planar_area_m2 : 0.0;
    result.cells.push_back(m);
  }
  return result;
}

std::string ReefMetricsCsv(const ReefMetrics& metrics) {
  std::string out =
      "ix,iy,u_min_m,v_min_m,surface_area_m2,planar_area_m2,rugosity,height_min_m,height_max_m,"
      "height_range_m,mean_slope_deg,point_density_per_m2,num_vertices,num_faces\n";
  char line[512];
  for (const CellMetrics& c : metrics.cells) {
    std::snprintf(line, sizeof(line),
                  "%lld,%lld,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%lld,%lld\n",
                  static_cast<long long>(c.ix), static_cast<long long>(c.iy), c.u_min_m, c.v_min_m,
                  c.surface_area_m2, c.planar_area_m2, c.rugosity, c.height_min_m, c.height_max_m,
                  c.height_range_m, c.mean_slope_deg, c.point_density_per_m2,
                  static_cast<long long>(c.num_vertices), static_cast<long long>(c.num_faces));
    out += line;
  }
  return out;
}

nlohmann::json ReefMetricsSummaryJson(const ReefMetrics& metrics) {
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  return {
      {"cell_size_m", metrics.cell_size_m},
      {"num_cells", metrics.cells.size()},
      {"surface_area_m2", metrics.surface_area_m2},
      {"planar_area_m2", metrics.planar_area_m2},
      {"rugosity", metrics.rugosity},
      {"height_min_m", metrics.height_min_m},
      {"height_max_m", metrics.height_max_m},
      {"height_range_m", metrics.height_range_m},
      {"mean_slope_deg", metrics.mean_slope_deg},
      {"num_vertices", metrics.num_vertices},
      {"num_faces", metrics.num_faces},
      {"num_vertical_faces", metrics.num_vertical_faces},
      {"plane",
       {{"origin", vec(metrics.plane.origin)},
        {"normal", vec(metrics.plane.normal)},
        {"u_axis", vec(metrics.plane.u_axis)},
        {"v_axis", vec(metrics.plane.v_axis)}}},
  };
}

}  // namespace reefmesh
