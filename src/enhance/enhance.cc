#include "enhance/enhance.h"

#include <cmath>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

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
          const int v = static_cast<int>(std::clamp(gray.at<float>(y, x), 0.0f, 1.0f) * (levels - 1) + 0.5f);
          out.at<float>(y, x) = static_cast<float>(map01[v]);
          break;
        }
        default: {
          const int v = static_cast<int>(std::clamp(gray.at<double>(y, x), 0.0, 1.0) * (levels - 1) + 0.5);
          out.at<double>(y, x) = map01[v];
        }
      }
    }
  }
  return out;
}

cv::Mat EnhanceChannel(const cv::Mat& gray, const EnhanceOptions& options) {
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

Status EnhanceOptions::Check() const {
  const Status c = clahe.Check();
  if (!c.ok()) return c.WithPrefix("clahe.");
  return stretch.Check().WithPrefix("stretch.");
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
    map[v] = total > cdf_min ? static_cast<double>(cdf - cdf_min) / static_cast<double>(total - cdf_min)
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
  if (options.method == EnhanceMethod::kNone) return image.clone();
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
