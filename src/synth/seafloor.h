#pragma once
// The procedural seafloor: a 2.5D heightfield z = h(x, y) in the world frame (z up, metres)
// with rolling relief, coral heads, boulders and sand ripples, and a multi-scale albedo.
//
// The true surface is the bilinear interpolation of a HeightGrid sampled from the model; the
// renderer intersects rays with exactly that surface, so the grid is the ground truth.
// Filling the grids is split into row ranges so that pipeline/ can run them in parallel.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "synth/synth_options.h"

namespace reefmesh::synth {

// An axis-aligned rectangle of the world's x-y plane, metres.
struct Extent {
  double x_min_m = 0, x_max_m = 0, y_min_m = 0, y_max_m = 0;
};

// A coral head or a boulder: a dome with an irregular outline.
struct Bump {
  double x_m, y_m, radius_m, height_m;
  double exponent;  // profile (1 - u^2)^exponent: < 1 steep-sided, > 1 pointed
  bool coral;
  uint64_t seed;
  Eigen::Vector3f albedo;  // its main colour (linear RGB)
};

class SeafloorModel {
 public:
  SeafloorModel(const SynthSeafloorOptions& options, uint64_t seed, const Extent& extent);

  struct Sample {
    double height_m = 0;
    double coral = 0;  // cover weights in [0, 1]
    double boulder = 0;
    int bump = -1;  // index of the dominant bump, -1 on sand
  };
  Sample Evaluate(double x_m, double y_m) const;
  // Linear RGB reflectance in (0, 1).
  Eigen::Vector3f Albedo(double x_m, double y_m) const;

  const std::vector<Bump>& bumps() const { return bumps_; }
  const Extent& extent() const { return extent_; }

 private:
  double BumpHeight(const Bump& b, double x_m, double y_m) const;

  SynthSeafloorOptions options_;
  uint64_t seed_;
  Extent extent_;
  std::vector<Bump> bumps_;
  // Bumps by 1 m bins for fast lookup: bins_[by * bin_cols_ + bx] lists bump indices.
  double bin_m_ = 1.0;
  int bin_cols_ = 0, bin_rows_ = 0;
  std::vector<std::vector<int>> bins_;
};

// Heights on a regular grid: z_m[r * cols + c] is the height at (origin_x_m + c * spacing_m,
// origin_y_m + r * spacing_m). Between samples the surface is bilinear.
struct HeightGrid {
  double origin_x_m = 0, origin_y_m = 0, spacing_m = 0;
  int cols = 0, rows = 0;
  std::vector<float> z_m;
  // Height gradient (dh/dx, dh/dy) per sample by central differences, for smooth shading.
  std::vector<float> gradient;
  // A max-mipmap for skipping empty space: level k holds the maximum height over squares of
  // 2^shift x 2^shift cells (finest first); a sample on a square's border bounds both squares.
  struct MaxLevel {
    int shift = 0;
    int cols = 0, rows = 0;
    std::vector<float> max_m;
    float Max(int c, int r) const {
      return max_m[static_cast<size_t>(r >> shift) * cols + (c >> shift)];
    }
  };
  // Square sides of 4, 16 and 64 cells: 2, 8 and 32 cm at the presets' 5 mm spacing.
  static constexpr std::array<int, 3> kMaxLevelShifts{2, 4, 6};
  std::vector<MaxLevel> max_levels;
  float min_z_m = 0, max_z_m = 0;

  double At(int c, int r) const { return z_m[static_cast<size_t>(r) * cols + c]; }
  bool Contains(double x_m, double y_m) const;
  // Bilinear height; NaN outside the grid.
  double Height(double x_m, double y_m) const;
  // Unit normal (z up) from the bilinearly blended sample gradients.
  Eigen::Vector3d Normal(double x_m, double y_m) const;
};

// Allocates a grid covering `extent` (rounded outwards to whole cells).
HeightGrid MakeHeightGrid(const Extent& extent, double spacing_m);
// Samples model heights into rows [row_begin, row_end).
void FillHeightRows(const SeafloorModel& model, HeightGrid& grid, int row_begin, int row_end);
// Gradients for rows [row_begin, row_end); all heights must be filled.
void FillGradientRows(HeightGrid& grid, int row_begin, int row_end);
// The max-mipmap and the height range; all heights must be filled.
void FinishHeightGrid(HeightGrid& grid);

// Albedo texture, linear RGB, sampled bilinearly.
struct AlbedoTexture {
  double origin_x_m = 0, origin_y_m = 0, spacing_m = 0;
  int cols = 0, rows = 0;
  std::vector<float> rgb;  // 3 floats per texel, row-major
  Eigen::Vector3f Sample(double x_m, double y_m) const;
};
AlbedoTexture MakeAlbedoTexture(const Extent& extent, double spacing_m);
void FillAlbedoRows(const SeafloorModel& model, AlbedoTexture& texture, int row_begin, int row_end);

// First intersection of the ray origin + t * direction (t > 0) with the bilinear surface of the
// grid: exact per cell (a quadratic in t), walking the max-mipmap down from its coarsest level
// and skipping every square the ray stays above. Nothing when the ray leaves the grid or points
// upwards.
struct RayHit {
  double t = 0;
  Eigen::Vector3d point_m;
};
std::optional<RayHit> IntersectRay(const HeightGrid& grid, const Eigen::Vector3d& origin_m,
                                   const Eigen::Vector3d& direction);

}  // namespace reefmesh::synth
