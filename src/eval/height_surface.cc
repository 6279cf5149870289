#include "eval/height_surface.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "util/check.h"

namespace reefmesh {
namespace {

constexpr int kMaxCellSubdivisions = 16;

// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d ClosestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  const double denom = 1 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

}  // namespace

Status SurfaceOptions::Check() const {
  return CheckRange("cell_subdivisions", cell_subdivisions, 1, kMaxCellSubdivisions);
}

HeightSurface::HeightSurface(const HeightGrid& grid, const SurfaceOptions& options) : grid_(grid) {
  options.Check().WithPrefix("surface.").ThrowIfInvalid();
  if (grid.rows < 2 || grid.cols < 2 ||
      grid.height_m.size() != static_cast<size_t>(grid.rows) * grid.cols || !(grid.spacing_m > 0)) {
    throw InputError("height grid: need at least 2x2 samples, rows * cols heights, spacing > 0");
  }
  max_height_m_ = *std::max_element(grid.height_m.begin(), grid.height_m.end());
  const int n = options.cell_subdivisions;
  fine_rows_ = (grid.rows - 1) * n + 1;
  fine_cols_ = (grid.cols - 1) * n + 1;
  fine_spacing_m_ = grid.spacing_m / n;
  fine_height_m_.resize(static_cast<size_t>(fine_rows_) * fine_cols_);
  for (int R = 0; R < fine_rows_; ++R) {
    const int r = std::min(R / n, grid.rows - 2);
    const double fr = static_cast<double>(R - r * n) / n;
    for (int C = 0; C < fine_cols_; ++C) {
      const int c = std::min(C / n, grid.cols - 2);
      const double fc = static_cast<double>(C - c * n) / n;
      fine_height_m_[static_cast<size_t>(R) * fine_cols_ + C] =
          (1 - fr) * ((1 - fc) * grid.at(r, c) + fc * grid.at(r, c + 1)) +
          fr * ((1 - fc) * grid.at(r + 1, c) + fc * grid.at(r + 1, c + 1));
    }
  }
}

double HeightSurface::HeightAt(double x_m, double y_m) const {
  const double u = std::clamp((x_m - grid_.origin_x_m) / grid_.spacing_m, 0.0,
                              static_cast<double>(grid_.cols - 1));
  const double v = std::clamp((y_m - grid_.origin_y_m) / grid_.spacing_m, 0.0,
                              static_cast<double>(grid_.rows - 1));
  const int c = std::min(static_cast<int>(u), grid_.cols - 2);
  const int r = std::min(static_cast<int>(v), grid_.rows - 2);
  const double fc = u - c, fr = v - r;
  return (1 - fr) * ((1 - fc) * grid_.at(r, c) + fc * grid_.at(r, c + 1)) +
         fr * ((1 - fc) * grid_.at(r + 1, c) + fc * grid_.at(r + 1, c + 1));
}

bool HeightSurface::Contains(double x_m, double y_m) const {
  return x_m >= min_x() && x_m <= max_x() && y_m >= min_y() && y_m <= max_y();
}

Eigen::Vector3d HeightSurface::FineVertex(int r, int c) const {
  return {grid_.origin_x_m + c * fine_spacing_m_, grid_.origin_y_m + r * fine_spacing_m_,
          fine_height_m_[static_cast<size_t>(r) * fine_cols_ + c]};
}

SurfacePoint HeightSurface::Closest(const Eigen::Vector3d& p, double max_distance_m) const {
  const int cell_rows = fine_rows_ - 1, cell_cols = fine_cols_ - 1;
  const auto cell_of = [&](double coord, double origin, int count) {
    const double u = std::floor((coord - origin) / fine_spacing_m_);
    return static_cast<int>(std::clamp(u, 0.0, static_cast<double>(count - 1)));
  };
  const int r0 = cell_of(p.y(), grid_.origin_y_m, cell_rows);
  const int c0 = cell_of(p.x(), grid_.origin_x_m, cell_cols);

  SurfacePoint best;
  double best_d2 = std::numeric_limits<double>::infinity();
  const auto test_cell = [&](int r, int c) {
    const Eigen::Vector3d a = FineVertex(r, c), b = FineVertex(r, c + 1);
    const Eigen::Vector3d d = FineVertex(r + 1, c), e = FineVertex(r + 1, c + 1);
    const Eigen::Vector3d tri[2][3] = {{a, b, e}, {a, e, d}};
    for (const auto& t : tri) {
      const Eigen::Vector3d q = ClosestOnTriangle(p, t[0], t[1], t[2]);
      const double d2 = (p - q).squaredNorm();
      if (d2 < best_d2) {
        best_d2 = d2;
        best.point = q;
        Eigen::Vector3d normal = (t[1] - t[0]).cross(t[2] - t[0]).normalized();
        if (normal.z() < 0) normal = -normal;
        best.normal = normal;
      }
    }
  };
  // Ring k (Chebyshev distance k from the start cell) is at least (k - 1) fine cells away.
  for (int k = 0;; ++k) {
    if (k > 0 && (k - 1) * fine_spacing_m_ >= std::min(std::sqrt(best_d2), max_distance_m)) break;
    if (r0 - k < 0 && r0 + k >= cell_rows && c0 - k < 0 && c0 + k >= cell_cols) break;
    for (int r = r0 - k; r <= r0 + k; ++r) {
      if (r < 0 || r >= cell_rows) continue;
      const bool edge_row = r == r0 - k || r == r0 + k;
      for (int c = c0 - k; c <= c0 + k; c += (edge_row || k == 0) ? 1 : 2 * k) {
        if (c >= 0 && c < cell_cols) test_cell(r, c);
      }
    }
  }
  best.distance_m = std::sqrt(best_d2);
  best.signed_distance_m = p.z() >= HeightAt(p.x(), p.y()) ? best.distance_m : -best.distance_m;
  return best;
}

bool HeightSurface::SegmentBlocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                   double end_margin_m) const {
  const Eigen::Vector3d d = to - from;
  const double length = d.norm();
  const double end = length - end_margin_m;
  if (!(end > 0)) return false;
  // Above the highest sample nothing can block: start where the segment gets that low.
  double start = 0;
  if (from.z() > max_height_m_) {
    if (!(to.z() < from.z())) return false;
    start = (from.z() - max_height_m_) / (from.z() - to.z()) * length;
  }
  const double step = grid_.spacing_m / 2;
  const Eigen::Vector3d dir = d / length;
  for (double t = start; t < end; t += step) {
    const Eigen::Vector3d q = from + t * dir;
    if (Contains(q.x(), q.y()) && q.z() < HeightAt(q.x(), q.y())) return true;
  }
  return false;
}

}  // namespace reefmesh
