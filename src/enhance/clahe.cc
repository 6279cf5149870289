#include "enhance/clahe.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/core.hpp>

#include "util/check.h"

namespace reefmesh {
namespace {

// MATLAB's tile size along one axis: ceil(n / t), made even.
void AxisLayout(int n, int t, int* tile, int* pre, int* post) {
  int td = (n % t == 0) ? n / t : n / t + 1;
  if (td % 2 == 1) ++td;
  const int pad = td * t - n;
  *tile = td;
  *pre = pad / 2;
  *post = pad - *pre;
}

// Bin of a value in [0, max_value] with n bins, as imhist/grayxform compute it.
inline int BinOf(double v, int nbins, double max_value) {
  const int b = static_cast<int>(v * ((nbins - 1) / max_value) + 0.5);
  return std::clamp(b, 0, nbins - 1);
}

// Row or column blend weights: the two tiles a padded coordinate blends and their weights
// (weights sum to the tile size; the half-tile borders use the nearest tile only).
struct AxisBlend {
  int tile0, tile1, w0, w1;
};
AxisBlend BlendAt(int y, int tile, int count) {
  const int half = tile / 2;
  if (y < half) return {0, 0, tile, 0};
  if (y >= half + (count - 1) * tile) return {count - 1, count - 1, tile, 0};
  const int j = (y - half) / tile;
  const int i = (y - half) % tile;
  return {j, j + 1, tile - i, i};
}

// Exact floor(n / d) for a fixed d without a per-pixel division: n * ceil(2^64 / d) / 2^64.
// Exact while n < 2^64 / d (Granlund-Montgomery), which Clahe checks before using it.
__extension__ typedef unsigned __int128 Uint128;  // GCC/Clang extension; one mul instruction
class ExactDivider {
 public:
  explicit ExactDivider(uint64_t d) : magic_(~uint64_t{0} / d + 1) {}
  uint64_t operator()(uint64_t n) const {
    return static_cast<uint64_t>((static_cast<Uint128>(n) * magic_) >> 64);
  }

 private:
  uint64_t magic_;
};

template <typename T>
constexpr double MaxValue() {
  if constexpr (std::is_same_v<T, uint8_t>) return 255.0;
  if constexpr (std::is_same_v<T, uint16_t>) return 65535.0;
  return 1.0;
}

template <typename T>
T ToPixel(double t) {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(t);
  } else {
    return static_cast<T>(MaxValue<T>() * t + 0.5);
  }
}

// Everything Clahe computes before blending, for one typed image.
template <typename T>
struct TileMaps {
  ClaheLayout layout;
  cv::Mat padded;            // padded input, type T
  std::vector<T> luts;       // per tile, lut_size entries, in the output type
  int lut_size = 0;
  std::vector<int> lut_index;  // integer types: value -> LUT index (after MATLAB's pre-lookup)
};

template <typename T>
TileMaps<T> BuildTileMaps(const cv::Mat& image, const ClaheOptions& options) {
  TileMaps<T> maps;
  ClaheLayout& L = maps.layout;
  L = ComputeClaheLayout(image.rows, image.cols, options);
  cv::copyMakeBorder(image, maps.padded, L.pad_top, L.pad_bottom, L.pad_left, L.pad_right,
                     cv::BORDER_REFLECT);  // MATLAB 'symmetric': c b a | a b c

  const int nb = options.nbins;
  const double vmax = MaxValue<T>();
  double lo = 0.0, hi = vmax;
  if (options.range == ClaheRange::kOriginal) {
    cv::minMaxLoc(image, &lo, &hi);
  }

  // Histogram bins of raw values, and the LUT index of each value after MATLAB's pre-lookup
  // through aLut (identity for 'full'; the 'original' quirk re-indexes, as MATLAB's code does).
  constexpr bool kInteger = std::is_integral_v<T>;
  std::vector<int> bin_of;
  if constexpr (kInteger) {
    const int values = static_cast<int>(vmax) + 1;
    bin_of.resize(values);
    maps.lut_index.resize(values);
    for (int v = 0; v < values; ++v) bin_of[v] = (nb == values) ? v : BinOf(v, nb, vmax);
    const int ilo = static_cast<int>(lo), ihi = static_cast<int>(hi);
    for (int v = 0; v < values; ++v) {
      int q = v;
      if (options.range == ClaheRange::kOriginal && ihi > ilo) {
        const int len = ihi + 1;
        const int idx = (len == values) ? v : static_cast<int>(v * ((len - 1) / vmax) + 0.5);
        const double a = idx >= ilo ? static_cast<double>(idx - ilo) / (ihi - ilo) : 0.0;
        q = static_cast<int>(vmax * a + 0.5);
      }
      maps.lut_index[v] = (nb == values) ? q : BinOf(q, nb, vmax);
    }
  }

  const int tr = options.num_tiles[0], tc = options.num_tiles[1];
  maps.lut_size = nb;
  maps.luts.resize(static_cast<size_t>(tr) * tc * nb);
  std::vector<int64_t> hist(nb);
  for (int r = 0; r < tr; ++r) {
    for (int c = 0; c < tc; ++c) {
      std::fill(hist.begin(), hist.end(), 0);
      for (int y = r * L.tile_rows; y < (r + 1) * L.tile_rows; ++y) {
        const T* row = maps.padded.template ptr<T>(y);
        for (int x = c * L.tile_cols; x < (c + 1) * L.tile_cols; ++x) {
          if constexpr (kInteger) {
            ++hist[bin_of[row[x]]];
          } else {
            ++hist[BinOf(row[x], nb, 1.0)];
          }
        }
      }
      ClipHistogram(hist, L.clip_count);
      const std::vector<double> t = MapHistogram(hist, L.pixels_per_tile, lo, hi, vmax, options);
      T* lut = &maps.luts[(static_cast<size_t>(r) * tc + c) * nb];
      for (int k = 0; k < nb; ++k) lut[k] = ToPixel<T>(t[k]);
    }
  }
  return maps;
}

// A run of output columns that blends the same two tile columns: the column weight of the
// second tile grows by one per pixel, so the inner loop needs no per-pixel table of weights.
struct ColumnSegment {
  int x_begin, x_end;  // output columns [x_begin, x_end)
  int tile0, tile1;    // tile columns blended
  int w1_begin;        // weight of tile1 at x_begin (weight of tile0 is tile_cols - w1)
};

std::vector<ColumnSegment> ColumnSegments(int cols, int pad_left, int tile_cols, int count) {
  std::vector<ColumnSegment> segments;
  for (int x = 0; x < cols; ++x) {
    const AxisBlend b = BlendAt(x + pad_left, tile_cols, count);
    if (segments.empty() || segments.back().tile0 != b.tile0 || segments.back().tile1 != b.tile1) {
      segments.push_back({x, x + 1, b.tile0, b.tile1, b.w1});
    } else {
      segments.back().x_end = x + 1;
    }
  }
  return segments;
}

template <typename T, bool kIdentityIndex>
void BlendRows(const TileMaps<T>& maps, const ClaheOptions& options, cv::Mat& out) {
  const ClaheLayout& L = maps.layout;
  const int tr = options.num_tiles[0], tc = options.num_tiles[1];
  const int nb = maps.lut_size;
  const std::vector<ColumnSegment> segments = ColumnSegments(out.cols, L.pad_left, L.tile_cols, tc);
  const int64_t n = static_cast<int64_t>(L.tile_rows) * L.tile_cols;  // even: tiles are even
  const ExactDivider divide(static_cast<uint64_t>(n));
  const int tw = L.tile_cols;
  for (int y = 0; y < out.rows; ++y) {
    const AxisBlend rb = BlendAt(y + L.pad_top, L.tile_rows, tr);
    const T* top = &maps.luts[static_cast<size_t>(rb.tile0) * tc * nb];
    const T* bottom = &maps.luts[static_cast<size_t>(rb.tile1) * tc * nb];
    const T* in = maps.padded.template ptr<T>(y + L.pad_top) + L.pad_left;
    T* dst = out.ptr<T>(y);
    for (const ColumnSegment& seg : segments) {
      const T* ul = top + static_cast<size_t>(seg.tile0) * nb;
      const T* ur = top + static_cast<size_t>(seg.tile1) * nb;
      const T* bl = bottom + static_cast<size_t>(seg.tile0) * nb;
      const T* br = bottom + static_cast<size_t>(seg.tile1) * nb;
      int64_t k = seg.w1_begin;
      for (int x = seg.x_begin; x < seg.x_end; ++x, ++k) {
        if constexpr (std::is_integral_v<T>) {
          const int idx = kIdentityIndex ? in[x] : maps.lut_index[in[x]];
          const int64_t s = rb.w0 * ((tw - k) * ul[idx] + k * ur[idx]) +
                            rb.w1 * ((tw - k) * bl[idx] + k * br[idx]);
          // Round half away from zero of s / n, with n even: floor((s + n/2) / n).
          dst[x] = static_cast<T>(divide(static_cast<uint64_t>(s + n / 2)));
        } else {
          const int idx = BinOf(in[x], nb, 1.0);
          const double kd = static_cast<double>(k), wd = static_cast<double>(tw - k);
          const double s = rb.w0 * (wd * ul[idx] + kd * ur[idx]) + rb.w1 * (wd * bl[idx] + kd * br[idx]);
          dst[x] = static_cast<T>(s / static_cast<double>(n));
        }
      }
    }
  }
}

template <typename T>
cv::Mat ClaheTyped(const cv::Mat& image, const ClaheOptions& options) {
  const TileMaps<T> maps = BuildTileMaps<T>(image, options);
  const ClaheLayout& L = maps.layout;
  if constexpr (std::is_integral_v<T>) {
    // The multiply-high division is exact for numerators below 2^64 / n.
    const double n = static_cast<double>(L.pixels_per_tile);
    if (MaxValue<T>() * n * n * 2.0 >= 1.8e19) {
      throw InputError("CLAHE tiles of " + std::to_string(L.pixels_per_tile) +
                       " pixels are too large: use more tiles");
    }
  }
  cv::Mat out(image.size(), image.type());
  bool identity = std::is_same_v<T, uint8_t>;
  for (size_t v = 0; identity && v < maps.lut_index.size(); ++v) identity = maps.lut_index[v] == static_cast<int>(v);
  if (identity) {
    BlendRows<T, true>(maps, options, out);
  } else {
    BlendRows<T, false>(maps, options, out);
  }
  return out;
}

void CheckImage(const cv::Mat& image) {
  if (image.empty() || image.channels() != 1) {
    throw InputError("CLAHE needs a single-channel image, got " +
                     std::to_string(image.channels()) + " channels");
  }
  if (image.rows < 2 || image.cols < 2) {
    throw InputError("CLAHE needs an image of at least 2x2 pixels, got " +
                     std::to_string(image.cols) + "x" + std::to_string(image.rows));
  }
}

}  // namespace

Status ClaheOptions::Check() const {
  if (num_tiles[0] < 2 || num_tiles[1] < 2) {
    return Status::Invalid("num_tiles = [" + std::to_string(num_tiles[0]) + ", " +
                           std::to_string(num_tiles[1]) + "]: each must be >= 2");
  }
  return FirstError({
      CheckRange("clip_limit", clip_limit, 0.0, 1.0),
      distribution == ClaheDistribution::kUniform ? Status::Ok() : CheckPositive("alpha", alpha),
      CheckRange("nbins", nbins, 2, 65536),
  });
}

ClaheLayout ComputeClaheLayout(int rows, int cols, const ClaheOptions& options) {
  ClaheLayout L;
  AxisLayout(rows, options.num_tiles[0], &L.tile_rows, &L.pad_top, &L.pad_bottom);
  AxisLayout(cols, options.num_tiles[1], &L.tile_cols, &L.pad_left, &L.pad_right);
  L.padded_rows = rows + L.pad_top + L.pad_bottom;
  L.padded_cols = cols + L.pad_left + L.pad_right;
  L.pixels_per_tile = static_cast<int64_t>(L.tile_rows) * L.tile_cols;
  const int64_t nb = options.nbins;
  const int64_t min_clip = (L.pixels_per_tile + nb - 1) / nb;
  L.clip_count = min_clip + static_cast<int64_t>(std::round(
                                options.clip_limit * static_cast<double>(L.pixels_per_tile - min_clip)));
  return L;
}

void ClipHistogram(std::vector<int64_t>& h, int64_t clip) {
  const int64_t nb = static_cast<int64_t>(h.size());
  int64_t excess = 0;
  for (int64_t v : h) excess += std::max<int64_t>(v - clip, 0);
  const int64_t inc = excess / nb;
  const int64_t upper = clip - inc;
  for (int64_t k = 0; k < nb; ++k) {
    if (h[k] > clip) {
      h[k] = clip;
    } else if (h[k] > upper) {
      excess -= clip - h[k];
      h[k] = clip;
    } else {
      excess -= inc;
      h[k] += inc;
    }
  }
  int64_t start = 0;
  while (excess > 0) {
    const int64_t step = std::max<int64_t>(nb / excess, 1);
    for (int64_t m = start; m < nb; m += step) {
      if (h[m] < clip) {
        ++h[m];
        if (--excess == 0) break;
      }
    }
    if (++start == nb) start = 0;
  }
}

std::vector<double> MapHistogram(const std::vector<int64_t>& h, int64_t pixels_per_tile, double lo,
                                 double hi, double max_value, const ClaheOptions& options) {
  const size_t nb = h.size();
  const double m_pix = static_cast<double>(pixels_per_tile);
  const double spread = hi - lo;
  const double alpha = options.alpha;
  const double eps = std::numeric_limits<double>::epsilon();
  std::vector<double> t(nb);
  double s = 0.0;
  for (size_t k = 0; k < nb; ++k) {
    s += static_cast<double>(h[k]);
    double m = 0.0;
    switch (options.distribution) {
      case ClaheDistribution::kUniform:
        m = std::min(lo + s * (spread / m_pix), hi);
        break;
      case ClaheDistribution::kExponential: {
        const double vmax = 1.0 - std::exp(-alpha);
        double val = (vmax * s) / m_pix;
        if (val >= 1.0) val = 1.0 - eps;
        const double temp = (-1.0 / alpha) * std::log(1.0 - val);
        m = std::min(lo + temp * spread, hi);
        break;
      }
      case ClaheDistribution::kRayleigh: {
        const double hconst = 2.0 * alpha * alpha;
        const double vmax = 1.0 - std::exp(-1.0 / hconst);
        double val = vmax * (s / m_pix);
        if (val >= 1.0) val = 1.0 - eps;
        const double temp = std::sqrt(-hconst * std::log(1.0 - val));
        m = std::min(lo + temp * spread, hi);
        break;
      }
    }
    t[k] = m / max_value;
  }
  return t;
}

std::vector<std::array<uint8_t, 256>> ClaheTileLutsU8(const cv::Mat& gray, const ClaheOptions& options) {
  options.Check().ThrowIfInvalid();
  CheckImage(gray);
  if (gray.type() != CV_8UC1) throw InputError("ClaheTileLutsU8 needs a CV_8UC1 image");
  const TileMaps<uint8_t> maps = BuildTileMaps<uint8_t>(gray, options);
  const size_t tiles = static_cast<size_t>(options.num_tiles[0]) * options.num_tiles[1];
  std::vector<std::array<uint8_t, 256>> out(tiles);
  for (size_t t = 0; t < tiles; ++t) {
    for (int v = 0; v < 256; ++v) out[t][v] = maps.luts[t * maps.lut_size + maps.lut_index[v]];
  }
  return out;
}

cv::Mat Clahe(const cv::Mat& gray, const ClaheOptions& options) {
  options.Check().ThrowIfInvalid();
  CheckImage(gray);
  switch (gray.depth()) {
    case CV_8U:
      return ClaheTyped<uint8_t>(gray, options);
    case CV_16U:
      return ClaheTyped<uint16_t>(gray, options);
    case CV_64F:
      return ClaheTyped<double>(gray, options);
    case CV_32F: {
      cv::Mat d, out;
      gray.convertTo(d, CV_64F);
      ClaheTyped<double>(d, options).convertTo(out, CV_32F);
      return out;
    }
    default:
      throw InputError("CLAHE supports 8-bit, 16-bit and floating-point images only");
  }
}

}  // namespace reefmesh
