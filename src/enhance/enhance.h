#pragma once
// Image enhancement before feature detection: none, global histogram equalisation, contrast
// stretching, or CLAHE (MATLAB adapthisteq semantics, see clahe.h).
//
// Colour images are enhanced on their lightness only, as MATLAB's documentation does for
// adapthisteq: convert to CIE L*a*b*, scale L to [0, 1] by L/100, enhance it on the double path,
// scale back and convert to the input's colour space; a* and b* (the chroma) are kept.

#include <array>
#include <opencv2/core/mat.hpp>
#include <span>

#include "enhance/clahe.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class EnhanceMethod { kNone, kHistEq, kStretch, kClahe };
constexpr std::array<EnumName<EnhanceMethod>, 4> kEnhanceMethodNames{{
    {EnhanceMethod::kNone, "none"},
    {EnhanceMethod::kHistEq, "he"},
    {EnhanceMethod::kStretch, "stretch"},
    {EnhanceMethod::kClahe, "clahe"},
}};
constexpr std::span<const EnumName<EnhanceMethod>> EnumNames(EnhanceMethod) {
  return kEnhanceMethodNames;
}

// Linear contrast stretch between two percentiles (MATLAB imadjust(I, stretchlim(I))).
struct StretchOptions {
  // Share of pixels saturated at the dark end, in percent (stretchlim's default 1%).
  double low_percent = 1.0;
  // Share of pixels saturated at the bright end, in percent (stretchlim's default 1%).
  double high_percent = 1.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("low_percent", low_percent);
    v("high_percent", high_percent);
  }
};

// off: never; on: always; auto: a stereo pair that keeps few valid points is reconstructed again
// with the snow suppressed (the pair stage decides; a lone image is never changed in auto).
enum class SnowMode { kOff, kOn, kAuto };
constexpr std::array<EnumName<SnowMode>, 3> kSnowModeNames{{
    {SnowMode::kOff, "off"},
    {SnowMode::kOn, "on"},
    {SnowMode::kAuto, "auto"},
}};
constexpr std::span<const EnumName<SnowMode>> EnumNames(SnowMode) { return kSnowModeNames; }

// Marine-snow suppression before the enhancement: small bright blobs (brighter than both the
// smoothed image's white top-hat and its local median by a contrast) are masked and filled from
// their surroundings (normalised convolution), so that detectors and stereo matchers see the floor
// behind the snow. Snow drifts between frames, so its keypoints break registration; its stereo
// points float above the floor. The image is smoothed too (denoise_sigma_px): such water is dim and
// noisy. On clear water it also removes bright floor texture, hence auto (docs/map.md has the
// figures).
struct SnowOptions {
  // off, on, or auto (only pairs with few valid points, see auto_max_point_fraction).
  SnowMode mode = SnowMode::kAuto;
  // auto: a pair whose valid points are fewer than this fraction of its left keypoints is
  // reconstructed again with snow suppressed, and the result with more valid points is kept.
  double auto_max_point_fraction = 0.05;
  // Largest blob radius treated as snow (the top-hat's disc), pixels (>= 1).
  int radius_px = 6;
  // Smallest brightness of a blob above its surroundings, fraction of the full range (> 0).
  double min_contrast = 0.06;
  // Extra Gaussian smoothing of the image the mask is found on (after denoise_sigma_px), pixels;
  // 1.5 on top of the denoising dropped faint snow and lost tracking 10 times on the turbid dive.
  double blur_sigma_px = 0.0;
  // The mask is grown by this many pixels to cover each blob's halo (>= 0).
  int dilate_px = 2;
  // The whole image is also smoothed by a Gaussian of this sigma, pixels (0: not): in dim, snowy
  // water sensor noise swamps the fine texture (the turbid dive lost tracking 11 times without
  // it, 3 times with it; docs/map.md).
  double denoise_sigma_px = 1.5;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("mode", mode);
    v("auto_max_point_fraction", auto_max_point_fraction);
    v("radius_px", radius_px);
    v("min_contrast", min_contrast);
    v("blur_sigma_px", blur_sigma_px);
    v("dilate_px", dilate_px);
    v("denoise_sigma_px", denoise_sigma_px);
  }
};

struct EnhanceOptions {
  // Enhancement method: none, he (global histogram equalisation), stretch, clahe.
  EnhanceMethod method = EnhanceMethod::kClahe;
  // Marine-snow suppression, applied first (to the lightness of colour images) when on.
  SnowOptions snow;
  // CLAHE parameters (used when method is clahe).
  ClaheOptions clahe;
  // Contrast stretch parameters (used when method is stretch).
  StretchOptions stretch;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("method", method);
    v("snow", snow);
    v("clahe", clahe);
    v("stretch", stretch);
  }
};

// Enhances a grey (1 channel) or BGR (3 channel) image of depth 8U, 16U or 32F/64F in [0, 1].
// Returns the same type and size. Throws InputError for other layouts or invalid options.
cv::Mat Enhance(const cv::Mat& image, const EnhanceOptions& options);

// Single-channel building blocks (same types as Clahe).
cv::Mat RemoveSnow(const cv::Mat& gray, const SnowOptions& options);
// RemoveSnow when `remove`, else gray itself (shared, not copied). Stages that read the grey
// original besides the enhanced image (sub-pixel refinement) read this one.
cv::Mat RemoveSnowIf(bool remove, const cv::Mat& gray, const SnowOptions& options);
cv::Mat EqualizeHistogram(const cv::Mat& gray);
cv::Mat StretchContrast(const cv::Mat& gray, const StretchOptions& options);

}  // namespace reefmesh
