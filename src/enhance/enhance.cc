#include "enhance/enhance.h"

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "util/check.h"

namespace reefmesh {
namespace {

double TypeMax(int depth) {
  switch (depth) {
    case CV_8U:
      return 255.0;
    case CV_16U:
      return 65535.0;
    default:
      return 1.0;
  }
}

// Integer values of an integer-typed image as a histogram over [0, max]; float images are
// binned into 65536 levels.
std::vector<int64_t> ValueHistogram(const cv::Mat& gray, int levels) {
  std::vector<int64_t> h(levels, 0);
  for (int y = 0; y < gray.rows; ++y) {
    for (int x = 0; x < gray.cols; ++x) {
      int v = 0;
      switch (gray.depth()) {
        case CV_8U:
          v = gray.at<uint8_t>(y, x);
          break;
        case CV_16U:
          v = gray.at<uint16_t>(y, x);
          break;
        case CV_32F:
          v = static_cast<int>(std::clamp(gray.at<float>(y, x), 0.0f, 1.0f) * (levels - 1) + 0.5f);
          break;
        default:
          v = static_cast<int>(std::clamp(gray.at<double>(y, x), 0.0, 1.0) * (levels - 1) + 0.5);
      }
      ++h[v];
    }
  }
  return h;
}

int Levels(int depth) { return depth == CV_8U ? 256 : 65536; }

// Applies a per-level mapping (levels entries, values in [0, 1]) to a single-channel image.
cv::Mat ApplyLevelMap(const cv::Mat& gray, const std::vector<double>& map01) {
  const int levels = static_cast<int>(map01.size());
  cv::Mat out(gray.size(), gray.type());
  for (int y = 0; y < gray.rows; ++y) {
    for (int x = 0; x < gray.cols; ++x) {
      switch (gray.depth()) {
        case CV_8U:
          out.at<uint8_t>(y, x) = static_cast<uint8_t>(255.0 * map01[gray.at<uint8_t>(y, x)] + 0.5);
          break;
        case CV_16U:
          out.at<uint16_t>(y, x) =
              static_cast<uint16_t>(65535.0 * map01[gray.at<uint16_t>(y, x)] + 0.5);
          break;
        case CV_32F: {
          const int v =
              static_cast<int>(std::clamp(gray.at<float>(y, x), 0.0f, 1.0f) * (levels - 1) + 0.5f);
          out.at<float>(y, x) = static_cast<float>(map01[v]);
          break;
        }
        default: {
          const int v =
              static_cast<int>(std::clamp(gray.at<double>(y, x), 0.0, 1.0) * (levels - 1) + 0.5);
          out.at<double>(y, x) = map01[v];
        }
      }
    }
  }
  return out;
}

cv::Mat EnhanceChannel(const cv::Mat& input, const EnhanceOptions& options) {
  const cv::Mat gray = RemoveSnowIf(options.snow.mode == SnowMode::kOn, input, options.snow);
  switch (options.method) {
    case EnhanceMethod::kNone:
      return gray.clone();
    case EnhanceMethod::kHistEq:
      return EqualizeHistogram(gray);
    case EnhanceMethod::kStretch:
      return StretchContrast(gray, options.stretch);
    case EnhanceMethod::kClahe:
      return Clahe(gray, options.clahe);
  }
  return gray.clone();
}

}  // namespace

Status StretchOptions::Check() const {
  return FirstError({CheckRange("low_percent", low_percent, 0.0, 50.0),
                     CheckRange("high_percent", high_percent, 0.0, 50.0)});
}

Status SnowOptions::Check() const {
  return FirstError({CheckRange("auto_max_point_fraction", auto_max_point_fraction, 0.0, 1.0),
                     CheckAtLeast("radius_px", radius_px, 1),
                     CheckPositive("min_contrast", min_contrast),
                     CheckAtLeast("blur_sigma_px", blur_sigma_px, 0.0),
                     CheckAtLeast("denoise_sigma_px", denoise_sigma_px, 0.0),
                     CheckAtLeast("dilate_px", dilate_px, 0)});
}

Status EnhanceOptions::Check() const {
  const Status s = snow.Check();
  if (!s.ok()) return s.WithPrefix("snow.");
  const Status c = clahe.Check();
  if (!c.ok()) return c.WithPrefix("clahe.");
  return stretch.Check().WithPrefix("stretch.");
}

cv::Mat RemoveSnow(const cv::Mat& gray, const SnowOptions& options) {
  options.Check().ThrowIfInvalid();
  if (gray.channels() != 1) throw InputError("snow removal needs a single-channel image");
  cv::Mat f;
  gray.convertTo(f, CV_32F, 1.0 / TypeMax(gray.depth()));
  if (options.denoise_sigma_px > 0) {
    cv::GaussianBlur(f, f, cv::Size(), options.denoise_sigma_px);
  }
  cv::Mat smooth;  // its own buffer: f keeps its own sharpness outside the snow
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(f, smooth, cv::Size(), options.blur_sigma_px);
  } else {
    smooth = f.clone();
  }
  const int r = options.radius_px;
  // Snow is a small bright blob: brighter than the opening by a disc of radius r (a white
  // top-hat) and also than the median around it, so that floor between dark texture dots
  // closer than 2r, which the opening alone reads as a bright ridge, stays.
  cv::Mat tophat, mask, smooth8, median8, median;
  cv::morphologyEx(smooth, tophat, cv::MORPH_TOPHAT,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
  smooth.convertTo(smooth8, CV_8U, 255.0);
  cv::medianBlur(smooth8, median8, 4 * r + 1);
  median8.convertTo(median, CV_32F, 1.0 / 255.0);
  cv::Mat above_median = smooth - median;
  cv::compare(cv::min(tophat, above_median), options.min_contrast, mask, cv::CMP_GT);
  if (options.dilate_px > 0) {
    const int d = options.dilate_px;
    cv::dilate(mask, mask,
               cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * d + 1, 2 * d + 1)));
  }
  if (cv::countNonZero(mask) == 0 && options.denoise_sigma_px <= 0) return gray.clone();
  // Normalised convolution: the Gaussian-weighted mean of the unmasked pixels around each
  // masked one (a smooth fill; cv::inpaint gave the same points at ten times the cost).
  cv::Mat keep, num, den;
  cv::compare(mask, 0, keep, cv::CMP_EQ);
  keep.convertTo(keep, CV_32F, 1.0 / 255.0);
  cv::GaussianBlur(f.mul(keep), num, cv::Size(), r);
  cv::GaussianBlur(keep, den, cv::Size(), r);
  cv::Mat fill = num / cv::max(den, 1e-3);
  fill.copyTo(f, mask);
  cv::Mat out;
  f.convertTo(out, gray.type(), TypeMax(gray.depth()));
  return out;
}

cv::Mat RemoveSnowIf(bool remove, const cv::Mat& gray, const SnowOptions& options) {
  return remove ? RemoveSnow(gray, options) : gray;
}

cv::Mat EqualizeHistogram(const cv::Mat& gray) {
  // Classic global equalisation: level v maps to (cdf(v) - cdf_min) / (N - cdf_min).
  const int levels = Levels(gray.depth());
  const std::vector<int64_t> h = ValueHistogram(gray, levels);
  const int64_t total = static_cast<int64_t>(gray.total());
  int64_t cdf_min = 0;
  for (int64_t c : h) {
    if (c > 0) {
      cdf_min = c;
      break;
    }
  }
  std::vector<double> map(levels, 0.0);
  int64_t cdf = 0;
  for (int v = 0; v < levels; ++v) {
    cdf += h[v];
    map[v] = total > cdf_min
                 ? static_cast<double>(cdf - cdf_min) / static_cast<double>(total - cdf_min)
                 : 0.0;
  }
  return ApplyLevelMap(gray, map);
}

cv::Mat StretchContrast(const cv::Mat& gray, const StretchOptions& options) {
  options.Check().ThrowIfInvalid();
  const int levels = Levels(gray.depth());
  const std::vector<int64_t> h = ValueHistogram(gray, levels);
  const double total = static_cast<double>(gray.total());
  // stretchlim: the lowest level whose cdf exceeds low%, and the level where it reaches 1-high%.
  int lo = 0, hi = levels - 1;
  double cdf = 0;
  bool found_lo = false;
  for (int v = 0; v < levels; ++v) {
    cdf += static_cast<double>(h[v]);
    if (!found_lo && cdf > total * options.low_percent / 100.0) {
      lo = v;
      found_lo = true;
    }
    if (cdf >= total * (1.0 - options.high_percent / 100.0)) {
      hi = v;
      break;
    }
  }
  if (hi <= lo) {  // flat image: stretchlim falls back to the full range
    lo = 0;
    hi = levels - 1;
  }
  std::vector<double> map(levels);
  for (int v = 0; v < levels; ++v) {
    map[v] = std::clamp(static_cast<double>(v - lo) / (hi - lo), 0.0, 1.0);
  }
  return ApplyLevelMap(gray, map);
}

cv::Mat Enhance(const cv::Mat& image, const EnhanceOptions& options) {
  options.Check().ThrowIfInvalid();
  if (image.empty()) throw InputError("cannot enhance an empty image");
  if (image.channels() == 1) return EnhanceChannel(image, options);
  if (image.channels() != 3) {
    throw InputError("enhancement needs a grey or a 3-channel colour image, got " +
                     std::to_string(image.channels()) + " channels");
  }
  if (options.method == EnhanceMethod::kNone && options.snow.mode != SnowMode::kOn) {
    return image.clone();
  }
  // Lightness only, as MATLAB's documentation does: L*a*b*, L / 100 in [0, 1], chroma kept.
  const double vmax = TypeMax(image.depth());
  cv::Mat bgr32, lab;
  image.convertTo(bgr32, CV_32F, 1.0 / vmax);
  cv::cvtColor(bgr32, lab, cv::COLOR_BGR2Lab);
  std::vector<cv::Mat> ch;
  cv::split(lab, ch);
  cv::Mat l01;
  ch[0].convertTo(l01, CV_64F, 1.0 / 100.0);
  cv::Mat l_enh = EnhanceChannel(l01, options);
  l_enh.convertTo(ch[0], CV_32F, 100.0);
  cv::merge(ch, lab);
  cv::Mat out32, out;
  cv::cvtColor(lab, out32, cv::COLOR_Lab2BGR);
  out32.convertTo(out, image.type(), vmax);  // saturating, rounding conversion
  return out;
}

}  // namespace reefmesh
