#pragma once
// Contrast-limited adaptive histogram equalisation with MATLAB `adapthisteq` semantics.
//
// Bit-exact with MATLAB on uint8 (see ../shared/reference/clahe/README.md, copied into
// tests/data/clahe/ORIGIN): symmetric padding to even tiles, integer clip-and-redistribute,
// uniform / exponential / Rayleigh target distributions, LUTs rounded to the output type before
// the bilinear blend, round half away from zero.
//
// The paper's clip limit is beta = M/N * (1 + alpha/100 * (S_max - 1)), with M pixels per tile,
// N histogram bins and S_max the maximum slope. MATLAB's ClipLimit c is that alpha/100 with
// S_max = N and M/N rounded up: clip = ceil(M/N) + round(c * (M - ceil(M/N))). So
// clip_limit = 0.01 is the paper's alpha = 1 at S_max = NBins; clip_limit = 1 disables clipping.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// Target histogram shape of each tile (MATLAB 'Distribution').
enum class ClaheDistribution { kUniform, kExponential, kRayleigh };
constexpr std::array<EnumName<ClaheDistribution>, 3> kClaheDistributionNames{{
    {ClaheDistribution::kUniform, "uniform"},
    {ClaheDistribution::kExponential, "exponential"},
    {ClaheDistribution::kRayleigh, "rayleigh"},
}};
constexpr std::span<const EnumName<ClaheDistribution>> EnumNames(ClaheDistribution) {
  return kClaheDistributionNames;
}

// Output range (MATLAB 'Range'): the type's full range, or the input's [min, max].
enum class ClaheRange { kFull, kOriginal };
constexpr std::array<EnumName<ClaheRange>, 2> kClaheRangeNames{{
    {ClaheRange::kFull, "full"},
    {ClaheRange::kOriginal, "original"},
}};
constexpr std::span<const EnumName<ClaheRange>> EnumNames(ClaheRange) { return kClaheRangeNames; }

struct ClaheOptions {
  // Target distribution of each tile's histogram (MATLAB 'Distribution').
  ClaheDistribution distribution = ClaheDistribution::kUniform;
  // Shape parameter of the exponential and Rayleigh distributions, > 0 (MATLAB 'Alpha').
  double alpha = 0.4;
  // Contrast limit in [0, 1]; 1 is plain adaptive equalisation (MATLAB 'ClipLimit').
  double clip_limit = 0.01;
  // Tile grid as [rows, cols], each >= 2 (MATLAB 'NumTiles'; cv::Size(cols, rows)).
  std::array<int, 2> num_tiles = {8, 8};
  // Histogram bins, 2 to 65536 (MATLAB 'NBins').
  int nbins = 256;
  // Output range: full range of the type, or the input's own [min, max] (MATLAB 'Range').
  ClaheRange range = ClaheRange::kFull;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("distribution", distribution);
    v("alpha", alpha);
    v("clip_limit", clip_limit);
    v("num_tiles", num_tiles);
    v("nbins", nbins);
    v("range", range);
  }
};

// Tile geometry and clip limit that MATLAB derives for an image size (for tests and reports).
struct ClaheLayout {
  int pad_top = 0, pad_bottom = 0, pad_left = 0, pad_right = 0;
  int padded_rows = 0, padded_cols = 0;
  int tile_rows = 0, tile_cols = 0;  // tile height and width in pixels (even)
  int64_t pixels_per_tile = 0;
  int64_t clip_count = 0;  // integer clip limit per histogram bin
};
ClaheLayout ComputeClaheLayout(int rows, int cols, const ClaheOptions& options);

// Clips a histogram at `clip_count` and redistributes the excess as MATLAB's clipHistogram.
void ClipHistogram(std::vector<int64_t>& histogram, int64_t clip_count);

// Maps a clipped histogram to the target distribution: T[k] in [0, 1] per bin, computed in
// double in MATLAB's operation order. `lo`, `hi` and `max_value` are in pixel units.
std::vector<double> MapHistogram(const std::vector<int64_t>& histogram, int64_t pixels_per_tile,
                                 double lo, double hi, double max_value,
                                 const ClaheOptions& options);

// Per-tile uint8 LUTs (256 entries per tile, tiles row-major) of a uint8 image, as MATLAB
// computes them before blending. For tests against MATLAB's intermediate values.
std::vector<std::array<uint8_t, 256>> ClaheTileLutsU8(const cv::Mat& gray, const ClaheOptions& options);

// CLAHE of a single-channel image: CV_8U, CV_16U, or CV_32F / CV_64F with values in [0, 1]
// (MATLAB's double path: no rounding of LUTs). Returns the same type and size. Throws
// InputError for other types, images smaller than 2x2, or options that fail Check().
cv::Mat Clahe(const cv::Mat& gray, const ClaheOptions& options);

}  // namespace reefmesh
