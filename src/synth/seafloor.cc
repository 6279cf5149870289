#include "synth/seafloor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "synth/noise.h"

namespace reefmesh::synth {
namespace {

// Streams of the seed, one per random element, so that adding one does not shift the others.
enum Stream : uint64_t {
  kRelief = 11,
  kCoralPlace = 12,
  kBoulderPlace = 13,
  kOutline = 14,
  kKnobs = 15,
  kRipple = 16,
  kRippleDir = 17,
  kTexture = 18,
  kGrain = 19,
  kBranch = 20,
  kSpots = 21,
  kPolyps = 22,
  kTint = 23,
};

double Smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Palettes (linear RGB) for coral heads, boulders and spots.
constexpr std::array<std::array<float, 3>, 6> kCoral{{{0.62f, 0.30f, 0.48f},
                                                      {0.70f, 0.52f, 0.25f},
                                                      {0.42f, 0.60f, 0.28f},
                                                      {0.80f, 0.45f, 0.48f},
                                                      {0.55f, 0.42f, 0.62f},
                                                      {0.78f, 0.68f, 0.40f}}};
constexpr std::array<std::array<float, 3>, 3> kBoulder{
    {{0.28f, 0.27f, 0.25f}, {0.36f, 0.32f, 0.26f}, {0.22f, 0.24f, 0.22f}}};
constexpr std::array<std::array<float, 3>, 5> kSpotColours{{{0.08f, 0.07f, 0.06f},
                                                            {0.85f, 0.80f, 0.70f},
                                                            {0.60f, 0.20f, 0.15f},
                                                            {0.15f, 0.30f, 0.12f},
                                                            {0.70f, 0.55f, 0.20f}}};

Eigen::Vector3f Colour(const std::array<float, 3>& c) { return {c[0], c[1], c[2]}; }

}  // namespace

SeafloorModel::SeafloorModel(const SynthSeafloorOptions& options, uint64_t seed,
                             const Extent& extent)
    : options_(options), seed_(seed), extent_(extent) {
  const double area_m2 = (extent.x_max_m - extent.x_min_m) * (extent.y_max_m - extent.y_min_m);
  auto place = [&](bool coral, Stream stream) {
    Rng rng(Hash(seed, stream));
    const double density = coral ? options.coral_per_m2 : options.boulder_per_m2;
    const int64_t n = rng.Poisson(density * area_m2);
    for (int64_t i = 0; i < n; ++i) {
      Bump b;
      b.coral = coral;
      b.x_m = rng.Uniform(extent.x_min_m, extent.x_max_m);
      b.y_m = rng.Uniform(extent.y_min_m, extent.y_max_m);
      if (coral) {
        b.radius_m = rng.Uniform(options.coral_radius_min_m, options.coral_radius_max_m);
        b.height_m = std::min(rng.Uniform(options.coral_height_min_m, options.coral_height_max_m),
                              1.2 * b.radius_m);
        b.exponent = rng.Uniform(0.6, 1.4);
        b.albedo = Colour(kCoral[rng.Next() % kCoral.size()]);
      } else {
        b.radius_m = rng.Uniform(options.boulder_radius_min_m, options.boulder_radius_max_m);
        b.height_m =
            std::min(rng.Uniform(options.boulder_height_min_m, options.boulder_height_max_m),
                     0.9 * b.radius_m);
        b.exponent = rng.Uniform(0.45, 0.7);
        b.albedo = Colour(kBoulder[rng.Next() % kBoulder.size()]);
      }
      b.seed = rng.Next();
      bumps_.push_back(b);
    }
  };
  place(true, kCoralPlace);
  place(false, kBoulderPlace);

  bin_cols_ = std::max(1, static_cast<int>(std::ceil((extent.x_max_m - extent.x_min_m) / bin_m_)));
  bin_rows_ = std::max(1, static_cast<int>(std::ceil((extent.y_max_m - extent.y_min_m) / bin_m_)));
  bins_.assign(static_cast<size_t>(bin_cols_) * bin_rows_, {});
  for (size_t i = 0; i < bumps_.size(); ++i) {
    const Bump& b = bumps_[i];
    const double reach = 1.35 * b.radius_m;  // the outline wobbles by up to 30 %
    const int bx0 = std::max(0, static_cast<int>((b.x_m - reach - extent.x_min_m) / bin_m_));
    const int bx1 =
        std::min(bin_cols_ - 1, static_cast<int>((b.x_m + reach - extent.x_min_m) / bin_m_));
    const int by0 = std::max(0, static_cast<int>((b.y_m - reach - extent.y_min_m) / bin_m_));
    const int by1 =
        std::min(bin_rows_ - 1, static_cast<int>((b.y_m + reach - extent.y_min_m) / bin_m_));
    for (int by = by0; by <= by1; ++by) {
      for (int bx = bx0; bx <= bx1; ++bx) bins_[by * bin_cols_ + bx].push_back(static_cast<int>(i));
    }
  }
}

double SeafloorModel::BumpHeight(const Bump& b, double x_m, double y_m) const {
  const double dx = x_m - b.x_m, dy = y_m - b.y_m;
  const double r2 = dx * dx + dy * dy;
  if (r2 > 1.35 * 1.35 * b.radius_m * b.radius_m) return 0.0;
  // Irregular outline: the radius varies with position (lobes), by up to about 30 %.
  const double wobble =
      Fbm(b.seed ^ kOutline, x_m / (0.6 * b.radius_m), y_m / (0.6 * b.radius_m), 2);
  const double radius = b.radius_m * (1.0 + 0.35 * wobble);
  const double u2 = r2 / (radius * radius);
  if (u2 >= 1.0) return 0.0;
  const double profile = std::pow(1.0 - u2, b.exponent);
  // Knobbly surface: coral polyps and branches, rock roughness.
  const double knob_scale_m = b.coral ? 0.035 : 0.06;
  const double knobs = Fbm(b.seed ^ kKnobs, x_m / knob_scale_m, y_m / knob_scale_m, 3);
  const double knob_amp = (b.coral ? 0.07 : 0.04) * b.height_m;
  return b.height_m * profile + knob_amp * knobs * std::sqrt(profile);
}

SeafloorModel::Sample SeafloorModel::Evaluate(double x_m, double y_m) const {
  Sample s;
  const double base =
      options_.relief_m * Fbm(Hash(seed_, kRelief), x_m / options_.relief_wavelength_m,
                              y_m / options_.relief_wavelength_m, 4);
  const int bx = static_cast<int>(std::floor((x_m - extent_.x_min_m) / bin_m_));
  const int by = static_cast<int>(std::floor((y_m - extent_.y_min_m) / bin_m_));
  double best = 0.0;
  if (bx >= 0 && bx < bin_cols_ && by >= 0 && by < bin_rows_) {
    for (int i : bins_[by * bin_cols_ + bx]) {
      const double h = BumpHeight(bumps_[i], x_m, y_m);
      if (h > best) {
        best = h;
        s.bump = i;
      }
    }
  }
  double cover = 0.0;
  if (s.bump >= 0) {
    cover = Smoothstep(0.0, 0.04 * bumps_[s.bump].height_m + 0.005, best);
    (bumps_[s.bump].coral ? s.coral : s.boulder) = cover;
  }
  // Sand ripples: crest direction wanders, crests are asymmetric, amplitude patchy.
  const double dir = 0.4 + 0.8 * Fbm(Hash(seed_, kRippleDir), x_m / 3.0, y_m / 3.0, 2);
  const double k = 2.0 * std::numbers::pi / options_.ripple_wavelength_m;
  const double phase = k * (std::cos(dir) * x_m + std::sin(dir) * y_m) +
                       2.5 * Fbm(Hash(seed_, kRipple), x_m / 0.6, y_m / 0.6, 2);
  const double patch = 0.6 + 0.4 * Fbm(Hash(seed_, kRipple) + 7, x_m / 1.5, y_m / 1.5, 2);
  const double ripple =
      options_.ripple_amplitude_m * patch * (std::sin(phase) + 0.25 * std::sin(2 * phase));
  s.height_m = base + best + ripple * (1.0 - cover);
  return s;
}

Eigen::Vector3f SeafloorModel::Albedo(double x_m, double y_m) const {
  const Sample s = Evaluate(x_m, y_m);
  const double contrast = options_.texture_contrast;
  // Multi-scale mottling from 0.8 m down to about 1 mm.
  const double mottle =
      Fbm(Hash(seed_, kTexture), x_m / 0.8, y_m / 0.8, options_.texture_octaves, 0.62);
  const double grain = Fbm(Hash(seed_, kGrain), x_m / 0.012, y_m / 0.012, 3);
  const double tint = Fbm(Hash(seed_, kTint), x_m / 1.7, y_m / 1.7, 2);
  Eigen::Vector3f sand(0.58f, 0.52f, 0.40f);
  sand += Eigen::Vector3f(0.06f, 0.02f, -0.04f) * static_cast<float>(tint);
  Eigen::Vector3f colour = sand * static_cast<float>(1.0 + contrast * (0.8 * mottle + 0.3 * grain));

  // Branch network (algae, rubble): thin ridges of warped noise.
  const double warp = 0.4 * Fbm(Hash(seed_, kBranch) + 1, x_m / 0.4, y_m / 0.4, 2);
  const double ridge =
      1.0 - std::abs(GradientNoise(Hash(seed_, kBranch), x_m / options_.branch_scale_m + warp,
                                   y_m / options_.branch_scale_m - warp));
  const double patchy =
      Smoothstep(-0.1, 0.45, Fbm(Hash(seed_, kBranch) + 2, x_m / 1.3, y_m / 1.3, 2));
  const double line = patchy * std::pow(ridge, 20.0);

  if (s.bump >= 0) {
    const Bump& b = bumps_[s.bump];
    double pattern;
    if (b.coral) {
      // Polyp cells: bright rims around dark centres at about 1 cm.
      const double cells = GradientNoise(b.seed ^ kPolyps, x_m / 0.009, y_m / 0.009);
      pattern = 1.0 + contrast * (0.6 * std::abs(cells) - 0.25 + 0.4 * mottle);
    } else {
      pattern = 1.0 + contrast * (0.45 * mottle + 0.35 * grain);
    }
    const double cover = std::max(s.coral, s.boulder);
    colour =
        colour * static_cast<float>(1.0 - cover) + b.albedo * static_cast<float>(cover * pattern);
  }
  // Dark lines on sand, pale ones on coral.
  const float line_gain = static_cast<float>(contrast * line * (s.coral > 0.5 ? 0.6 : -0.65));
  colour *= 1.0f + line_gain;

  // Spots: discs on a jittered lattice, of random size and colour.
  if (options_.spots_per_m2 > 0) {
    const double cell_m = 1.0 / std::sqrt(options_.spots_per_m2);
    const int64_t cx = static_cast<int64_t>(std::floor(x_m / cell_m));
    const int64_t cy = static_cast<int64_t>(std::floor(y_m / cell_m));
    for (int64_t j = cy - 1; j <= cy + 1; ++j) {
      for (int64_t i = cx - 1; i <= cx + 1; ++i) {
        const uint64_t h = Hash(seed_, kSpots, i, j);
        const double px = (i + ToUnit(h)) * cell_m;
        const double py = (j + ToUnit(Mix64(h))) * cell_m;
        const double radius = options_.spot_radius_m * (0.3 + 1.4 * ToUnit(Mix64(h + 1)));
        const double d = std::hypot(x_m - px, y_m - py);
        if (d < radius) {
          const double w = Smoothstep(radius, 0.7 * radius, d);
          const Eigen::Vector3f spot = Colour(kSpotColours[Mix64(h + 2) % kSpotColours.size()]);
          colour = colour * static_cast<float>(1 - w) + spot * static_cast<float>(w);
        }
      }
    }
  }
  return colour.cwiseMax(0.02f).cwiseMin(0.95f);
}

bool HeightGrid::Contains(double x_m, double y_m) const {
  const double u = (x_m - origin_x_m) / spacing_m, v = (y_m - origin_y_m) / spacing_m;
  return u >= 0 && v >= 0 && u <= cols - 1 && v <= rows - 1;
}

double HeightGrid::Height(double x_m, double y_m) const {
  const double u = (x_m - origin_x_m) / spacing_m, v = (y_m - origin_y_m) / spacing_m;
  if (!(u >= 0 && v >= 0 && u <= cols - 1 && v <= rows - 1))
    return std::numeric_limits<double>::quiet_NaN();
  const int c = std::min(static_cast<int>(u), cols - 2),
            r = std::min(static_cast<int>(v), rows - 2);
  const double fu = u - c, fv = v - r;
  const double z00 = At(c, r), z10 = At(c + 1, r), z01 = At(c, r + 1), z11 = At(c + 1, r + 1);
  return z00 + (z10 - z00) * fu + (z01 - z00) * fv + (z00 - z10 - z01 + z11) * fu * fv;
}

Eigen::Vector3d HeightGrid::Normal(double x_m, double y_m) const {
  const double u = std::clamp((x_m - origin_x_m) / spacing_m, 0.0, cols - 1.0);
  const double v = std::clamp((y_m - origin_y_m) / spacing_m, 0.0, rows - 1.0);
  const int c = std::min(static_cast<int>(u), cols - 2),
            r = std::min(static_cast<int>(v), rows - 2);
  const double fu = u - c, fv = v - r;
  auto g = [&](int cc, int rr, int k) {
    return gradient[2 * (static_cast<size_t>(rr) * cols + cc) + k];
  };
  double grad[2];
  for (int k = 0; k < 2; ++k) {
    grad[k] = (1 - fv) * ((1 - fu) * g(c, r, k) + fu * g(c + 1, r, k)) +
              fv * ((1 - fu) * g(c, r + 1, k) + fu * g(c + 1, r + 1, k));
  }
  return Eigen::Vector3d(-grad[0], -grad[1], 1.0).normalized();
}

HeightGrid MakeHeightGrid(const Extent& extent, double spacing_m) {
  HeightGrid g;
  g.spacing_m = spacing_m;
  g.origin_x_m = std::floor(extent.x_min_m / spacing_m) * spacing_m;
  g.origin_y_m = std::floor(extent.y_min_m / spacing_m) * spacing_m;
  g.cols = static_cast<int>(std::ceil((extent.x_max_m - g.origin_x_m) / spacing_m)) + 1;
  g.rows = static_cast<int>(std::ceil((extent.y_max_m - g.origin_y_m) / spacing_m)) + 1;
  g.z_m.assign(static_cast<size_t>(g.cols) * g.rows, 0.0f);
  g.gradient.assign(2 * g.z_m.size(), 0.0f);
  return g;
}

void FillHeightRows(const SeafloorModel& model, HeightGrid& grid, int row_begin, int row_end) {
  for (int r = row_begin; r < row_end; ++r) {
    const double y = grid.origin_y_m + r * grid.spacing_m;
    for (int c = 0; c < grid.cols; ++c) {
      grid.z_m[static_cast<size_t>(r) * grid.cols + c] =
          static_cast<float>(model.Evaluate(grid.origin_x_m + c * grid.spacing_m, y).height_m);
    }
  }
}

void FillGradientRows(HeightGrid& grid, int row_begin, int row_end) {
  for (int r = row_begin; r < row_end; ++r) {
    const int r0 = std::max(r - 1, 0), r1 = std::min(r + 1, grid.rows - 1);
    for (int c = 0; c < grid.cols; ++c) {
      const int c0 = std::max(c - 1, 0), c1 = std::min(c + 1, grid.cols - 1);
      const size_t i = 2 * (static_cast<size_t>(r) * grid.cols + c);
      grid.gradient[i] =
          static_cast<float>((grid.At(c1, r) - grid.At(c0, r)) / ((c1 - c0) * grid.spacing_m));
      grid.gradient[i + 1] =
          static_cast<float>((grid.At(c, r1) - grid.At(c, r0)) / ((r1 - r0) * grid.spacing_m));
    }
  }
}

void FinishHeightGrid(HeightGrid& grid) {
  const int cell_cols = grid.cols - 1, cell_rows = grid.rows - 1;
  grid.max_levels.clear();
  for (const int shift : HeightGrid::kMaxLevelShifts) {
    HeightGrid::MaxLevel level;
    level.shift = shift;
    level.cols = ((cell_cols - 1) >> shift) + 1;
    level.rows = ((cell_rows - 1) >> shift) + 1;
    level.max_m.assign(static_cast<size_t>(level.cols) * level.rows,
                       -std::numeric_limits<float>::infinity());
    grid.max_levels.push_back(std::move(level));
  }
  grid.min_z_m = std::numeric_limits<float>::infinity();
  grid.max_z_m = -std::numeric_limits<float>::infinity();
  for (int r = 0; r < grid.rows; ++r) {
    for (int c = 0; c < grid.cols; ++c) {
      const float z = grid.z_m[static_cast<size_t>(r) * grid.cols + c];
      grid.min_z_m = std::min(grid.min_z_m, z);
      grid.max_z_m = std::max(grid.max_z_m, z);
      // Sample (c, r) is a corner of cells c - 1 and c (r - 1 and r).
      for (HeightGrid::MaxLevel& level : grid.max_levels) {
        const int r0 = std::max(0, r - 1) >> level.shift,
                  r1 = std::min(cell_rows - 1, r) >> level.shift;
        const int c0 = std::max(0, c - 1) >> level.shift,
                  c1 = std::min(cell_cols - 1, c) >> level.shift;
        for (int sr = r0; sr <= r1; ++sr) {
          for (int sc = c0; sc <= c1; ++sc) {
            float& m = level.max_m[static_cast<size_t>(sr) * level.cols + sc];
            m = std::max(m, z);
          }
        }
      }
    }
  }
}

Eigen::Vector3f AlbedoTexture::Sample(double x_m, double y_m) const {
  const double u = std::clamp((x_m - origin_x_m) / spacing_m, 0.0, cols - 1.0);
  const double v = std::clamp((y_m - origin_y_m) / spacing_m, 0.0, rows - 1.0);
  const int c = std::min(static_cast<int>(u), cols - 2),
            r = std::min(static_cast<int>(v), rows - 2);
  const float fu = static_cast<float>(u - c), fv = static_cast<float>(v - r);
  const float* p00 = &rgb[3 * (static_cast<size_t>(r) * cols + c)];
  const float* p01 = p00 + 3 * static_cast<size_t>(cols);
  Eigen::Vector3f out;
  for (int k = 0; k < 3; ++k) {
    out[k] = (1 - fv) * ((1 - fu) * p00[k] + fu * p00[k + 3]) +
             fv * ((1 - fu) * p01[k] + fu * p01[k + 3]);
  }
  return out;
}

AlbedoTexture MakeAlbedoTexture(const Extent& extent, double spacing_m) {
  AlbedoTexture t;
  t.spacing_m = spacing_m;
  t.origin_x_m = extent.x_min_m;
  t.origin_y_m = extent.y_min_m;
  t.cols = static_cast<int>(std::ceil((extent.x_max_m - extent.x_min_m) / spacing_m)) + 1;
  t.rows = static_cast<int>(std::ceil((extent.y_max_m - extent.y_min_m) / spacing_m)) + 1;
  t.rgb.assign(3 * static_cast<size_t>(t.cols) * t.rows, 0.0f);
  return t;
}

void FillAlbedoRows(const SeafloorModel& model, AlbedoTexture& texture, int row_begin,
                    int row_end) {
  for (int r = row_begin; r < row_end; ++r) {
    const double y = texture.origin_y_m + r * texture.spacing_m;
    for (int c = 0; c < texture.cols; ++c) {
      const Eigen::Vector3f a = model.Albedo(texture.origin_x_m + c * texture.spacing_m, y);
      float* p = &texture.rgb[3 * (static_cast<size_t>(r) * texture.cols + c)];
      p[0] = a[0];
      p[1] = a[1];
      p[2] = a[2];
    }
  }
}

std::optional<RayHit> IntersectRay(const HeightGrid& grid, const Eigen::Vector3d& o,
                                   const Eigen::Vector3d& d) {
  if (!(d.z() < 0)) return std::nullopt;
  constexpr double kNudge = 1e-9;  // metres of t past a square's border, to land in the next one
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double s = grid.spacing_m;
  const int cell_cols = grid.cols - 1, cell_rows = grid.rows - 1;
  // The walk is in cell units: position (px, py) = (o - grid origin) / s + t * (dx, dy).
  const double ox = (o.x() - grid.origin_x_m) / s, oy = (o.y() - grid.origin_y_m) / s;
  const double dx = d.x() / s, dy = d.y() / s;
  const double inv_dx = dx != 0 ? 1.0 / dx : kInf, inv_dy = dy != 0 ? 1.0 / dy : kInf;
  // Exit parameter of the square of side n cells whose low corner is cell (c0, r0).
  auto exit_t = [&](int c0, int r0, int n) {
    const double tx = dx > 0 ? (c0 + n - ox) * inv_dx : dx < 0 ? (c0 - ox) * inv_dx : kInf;
    const double ty = dy > 0 ? (r0 + n - oy) * inv_dy : dy < 0 ? (r0 - oy) * inv_dy : kInf;
    return std::min(tx, ty);
  };
  // Only the slab between the highest and lowest sample can hold the hit.
  double t = std::max(0.0, (grid.max_z_m - o.z()) / d.z());
  const double t_end = (grid.min_z_m - o.z()) / d.z();
  // Walk levels 0..top-1 are the mipmap's (finest first), level -1 is single cells.
  const int top = static_cast<int>(grid.max_levels.size());
  int level = top - 1;
  int prev_c = -1, prev_r = -1;
  while (t <= t_end) {
    const double px = ox + t * dx, py = oy + t * dy;
    if (!(px >= 0 && px <= cell_cols && py >= 0 && py <= cell_rows)) return std::nullopt;
    const int c = std::min(static_cast<int>(px), cell_cols - 1);
    const int r = std::min(static_cast<int>(py), cell_rows - 1);
    // After a step, climb to the coarsest square that is new to the walk: the squares above it
    // were entered before and not skipped.
    if (prev_c >= 0) {
      while (level + 1 < top) {
        const int shift = grid.max_levels[level + 1].shift;
        if ((c >> shift) == (prev_c >> shift) && (r >> shift) == (prev_r >> shift)) break;
        ++level;
      }
    }
    prev_c = c;
    prev_r = r;
    if (level >= 0) {
      const HeightGrid::MaxLevel& m = grid.max_levels[level];
      const int n = 1 << m.shift;
      const double t_exit = exit_t((c >> m.shift) << m.shift, (r >> m.shift) << m.shift, n);
      if (o.z() + d.z() * t_exit > m.Max(c, r)) {
        t = t_exit + kNudge;  // the ray stays above this whole square
      } else {
        --level;  // look inside it, at the same t
        prev_c = -1;
      }
      continue;
    }
    // Exact intersection with the bilinear patch of cell (c, r) over [t, t_cell].
    const double t_cell = std::min(exit_t(c, r, 1), t_end);
    const double z00 = grid.At(c, r), z10 = grid.At(c + 1, r), z01 = grid.At(c, r + 1),
                 z11 = grid.At(c + 1, r + 1);
    const double b = z10 - z00, cc = z01 - z00, e = z00 - z10 - z01 + z11;
    const double u0 = px - c, v0 = py - r;
    const double pz = o.z() + t * d.z();
    const double C = pz - (z00 + b * u0 + cc * v0 + e * u0 * v0);
    if (C <= 0) return RayHit{t, o + t * d};
    const double B = d.z() - (b * dx + cc * dy + e * (u0 * dy + v0 * dx));
    const double A = -e * dx * dy;
    const double len = t_cell - t;
    double root = kInf;
    if (std::abs(A) * len < 1e-12 * std::abs(B)) {
      if (B < 0) root = -C / B;
    } else {
      const double disc = B * B - 4 * A * C;
      if (disc >= 0) {
        const double q = -0.5 * (B + std::copysign(std::sqrt(disc), B));
        for (double cand : {q / A, q != 0 ? C / q : kInf}) {
          if (cand >= 0 && cand < root) root = cand;
        }
      }
    }
    if (root <= len) return RayHit{t + root, o + (t + root) * d};
    t = t_cell + kNudge;
  }
  return std::nullopt;
}

}  // namespace reefmesh::synth
