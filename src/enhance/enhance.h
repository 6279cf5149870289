#pragma once
// Image enhancement before feature detection: none, global histogram equalisation, contrast
// stretching, or CLAHE (MATLAB adapthisteq semantics, see clahe.h).
//
// Colour images are enhanced on their lightness only, as MATLAB's documentation does for
// adapthisteq: convert to CIE L*a*b*, scale L to [0, 1] by L/100, enhance it on the double path,
// scale back and convert to the input's colour space; a* and b* (the chroma) are kept.

#include <array>
#include <span>

#include <opencv2/core/mat.hpp>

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

struct EnhanceOptions {
  // Enhancement method: none, he (global histogram equalisation), stretch, clahe.
  EnhanceMethod method = EnhanceMethod::kClahe;
  // CLAHE parameters (used when method is clahe).
  ClaheOptions clahe;
  // Contrast stretch parameters (used when method is stretch).
  StretchOptions stretch;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("method", method);
    v("clahe", clahe);
    v("stretch", stretch);
  }
};

// Enhances a grey (1 channel) or BGR (3 channel) image of depth 8U, 16U or 32F/64F in [0, 1].
// Returns the same type and size. Throws InputError for other layouts or invalid options.
cv::Mat Enhance(const cv::Mat& image, const EnhanceOptions& options);

// Single-channel building blocks (same types as Clahe).
cv::Mat EqualizeHistogram(const cv::Mat& gray);
cv::Mat StretchContrast(const cv::Mat& gray, const StretchOptions& options);

}  // namespace reefmesh
