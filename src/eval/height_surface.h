#pragma once
// The true seafloor as a queryable surface: the bilinear interpolant of a height grid, with
// exact point-to-surface distances.
//
// Distances are exact to a piecewise-planar surface: every grid cell is split into
// `cell_subdivisions`^2 sub-cells whose corners lie on the bilinear patch, each sub-cell into
// two triangles. The planar surface departs from the bilinear one by at most
// |h00 - h10 - h01 + h11| / (4 n^2) per cell (the patch's twist), far below a millimetre for any
// grid fine enough to describe a seafloor. Exact point-to-triangle distance is used instead of
// the vertical distance because the latter overstates errors on slopes by 1 / cos(slope).
//
// The search is exact as well: the nearest point lies within the vertical distance, and rings of
// cells are searched outwards until no farther cell can hold a closer point.

#include <Eigen/Core>
#include <limits>

#include "io/dive_gt.h"
#include "util/status.h"

namespace reefmesh {

struct SurfaceOptions {
  // Sub-cells per grid cell side for the piecewise-planar approximation of the bilinear patch,
  // in [1, 16]; the approximation error falls with its square.
  int cell_subdivisions = 2;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("cell_subdivisions", cell_subdivisions);
  }
};

struct SurfacePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    // nearest surface point, world
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // upward unit normal of its triangle
  double distance_m = 0;                              // |query - point|
  double signed_distance_m = 0;                       // distance_m, negative below the surface
};

class HeightSurface {
 public:
  // Throws InputError for a grid with fewer than 2x2 samples, a size mismatch or bad options.
  HeightSurface(const HeightGrid& grid, const SurfaceOptions& options);

  // Bilinear height at (x, y); outside the footprint the nearest border value.
  double HeightAt(double x_m, double y_m) const;
  // Whether (x, y) lies in the grid's footprint.
  bool Contains(double x_m, double y_m) const;
  // Nearest point of the surface to `p_world` (the surface ends at the footprint's border). The
  // search may stop once no point closer than `max_distance_m` can remain: a result farther
  // than that is then not necessarily the nearest.
  SurfacePoint Closest(const Eigen::Vector3d& p_world,
                       double max_distance_m = std::numeric_limits<double>::infinity()) const;
  // Whether the segment from `from` to `to` passes below the surface anywhere farther than
  // `end_margin_m` from `to`. Sampled every half grid spacing (the interpolant's resolution).
  bool SegmentBlocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                      double end_margin_m) const;

  double min_x() const { return grid_.origin_x_m; }
  double min_y() const { return grid_.origin_y_m; }
  double max_x() const { return grid_.origin_x_m + (grid_.cols - 1) * grid_.spacing_m; }
  double max_y() const { return grid_.origin_y_m + (grid_.rows - 1) * grid_.spacing_m; }
  const HeightGrid& grid() const { return grid_; }

 private:
  Eigen::Vector3d FineVertex(int r, int c) const;

  HeightGrid grid_;
  double max_height_m_ = 0;
  // Bilinear samples at spacing / n: (grid.rows - 1) * n + 1 rows.
  int fine_rows_ = 0, fine_cols_ = 0;
  double fine_spacing_m_ = 0;
  std::vector<double> fine_height_m_;
};

}  // namespace reefmesh
