#pragma once
// Sub-pixel disparity refinement of stereo matches on rectified images.
//
// SIFT locates a keypoint to a few tenths of a pixel independently in each image; the depth of a
// match depends only on the disparity, so the right point is re-located against the left
// point's window along the same rectified row: ZNCC over whole-pixel shifts around the matched
// disparity, a parabola through the peak, then (by default) 1-D Lucas-Kanade with a gain and an
// offset, which has no parabola "pixel locking" bias. Windows are sampled bicubically (bilinear
// sampling biases sub-pixel shifts towards whole pixels). The left point never moves.

#include <array>
#include <opencv2/core.hpp>
#include <span>

#include "geometry/stereo_rig.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// zncc_parabola: parabola through the ZNCC peak; lucas_kanade: then 1-D Lucas-Kanade of a
// shifted window; affine_lucas_kanade: the disparity may vary linearly over the window (slanted
// surfaces).
enum class SubpixelMethod { kZnccParabola, kLucasKanade, kAffineLucasKanade };
constexpr std::array<EnumName<SubpixelMethod>, 3> kSubpixelMethodNames{{
    {SubpixelMethod::kZnccParabola, "zncc_parabola"},
    {SubpixelMethod::kLucasKanade, "lucas_kanade"},
    {SubpixelMethod::kAffineLucasKanade, "affine_lucas_kanade"},
}};
constexpr std::span<const EnumName<SubpixelMethod>> EnumNames(SubpixelMethod) {
  return kSubpixelMethodNames;
}

// How windows are sampled between pixels: Keys' cubic convolution of the pixels, or the cubic
// B-spline through them (coefficients prefiltered once per pair), which smooths less at half-pixel
// shifts and so biases the sub-pixel disparity less.
enum class SubpixelInterpolation { kCubicConvolution, kCubicBSpline };
constexpr std::array<EnumName<SubpixelInterpolation>, 2> kSubpixelInterpolationNames{{
    {SubpixelInterpolation::kCubicConvolution, "cubic_convolution"},
    {SubpixelInterpolation::kCubicBSpline, "cubic_bspline"},
}};
constexpr std::span<const EnumName<SubpixelInterpolation>> EnumNames(SubpixelInterpolation) {
  return kSubpixelInterpolationNames;
}

enum class SubpixelStatus {
  kRefined,
  kOutOfImage,      // a window leaves the rectified image
  kLowTexture,      // the left window is too flat for a correlation
  kPeakAtBorder,    // best ZNCC at the end of the search range: the true peak may lie outside
  kDiverged,        // Lucas-Kanade left its bounds (a pixel from the ZNCC peak, vertical offset)
  kLowCorrelation,  // ZNCC at the refined disparity below min_zncc
  kDepthEdge,       // a small centred window disagrees with the full window
};
constexpr std::array<EnumName<SubpixelStatus>, 7> kSubpixelStatusNames{{
    {SubpixelStatus::kRefined, "refined"},
    {SubpixelStatus::kOutOfImage, "out_of_image"},
    {SubpixelStatus::kLowTexture, "low_texture"},
    {SubpixelStatus::kPeakAtBorder, "peak_at_border"},
    {SubpixelStatus::kDiverged, "diverged"},
    {SubpixelStatus::kLowCorrelation, "low_correlation"},
    {SubpixelStatus::kDepthEdge, "depth_edge"},
}};
constexpr std::span<const EnumName<SubpixelStatus>> EnumNames(SubpixelStatus) {
  return kSubpixelStatusNames;
}

struct SubpixelOptions {
  // Refine matches (needs the rectified pair).
  bool enabled = true;
  // Refine on the enhanced images the features were found on instead of the grey originals (the
  // pair pipeline reads this). Off: CLAHE maps the two views differently, which biased the
  // sample dive's depths by +6 mm.
  bool on_enhanced = false;
  // Final sub-pixel step after the ZNCC search.
  SubpixelMethod method = SubpixelMethod::kLucasKanade;
  // Sampling between pixels: cubic_convolution or cubic_bspline.
  SubpixelInterpolation interpolation = SubpixelInterpolation::kCubicBSpline;
  // Half size of the square matching window, pixels (window 2r+1).
  int window_radius_px = 5;
  // Whole-pixel disparity shifts searched either side of the matched disparity.
  int search_radius_px = 2;
  // Lowest accepted ZNCC at the refined disparity, in [-1, 1].
  double min_zncc = 0.8;
  // Lowest grey-level standard deviation of the left window.
  double min_window_stddev = 1.0;
  // Lucas-Kanade iteration limit and convergence step, pixels.
  int max_iterations = 20;
  double step_tolerance_px = 1e-4;
  // Lucas-Kanade also estimates a vertical offset of the right window (residual rectification
  // error), up to max_vertical_offset_px before the fit counts as diverged. Off by default: on
  // the Middlebury pairs it made the depth error worse.
  bool estimate_vertical_offset = false;
  double max_vertical_offset_px = 1.0;
  // Depth-edge check: the ZNCC peak of a small centred window (radius in pixels) must lie within
  // max_center_disagreement_px of the refined disparity, else the match straddles a depth edge.
  bool check_center_window = true;
  int center_window_radius_px = 2;
  double max_center_disagreement_px = 0.5;
  // The small window judges only where its own best ZNCC reaches this, in [-1, 1]: in noise or
  // haze a 5x5 window's peak wanders and would reject good matches (-1: always judges).
  double center_window_min_zncc = 0.8;
  // affine_lucas_kanade: largest |disparity change per pixel| before the fit counts as diverged.
  double max_disparity_gradient = 0.5;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("on_enhanced", on_enhanced);
    v("method", method);
    v("interpolation", interpolation);
    v("window_radius_px", window_radius_px);
    v("search_radius_px", search_radius_px);
    v("min_zncc", min_zncc);
    v("min_window_stddev", min_window_stddev);
    v("max_iterations", max_iterations);
    v("step_tolerance_px", step_tolerance_px);
    v("estimate_vertical_offset", estimate_vertical_offset);
    v("max_vertical_offset_px", max_vertical_offset_px);
    v("check_center_window", check_center_window);
    v("center_window_radius_px", center_window_radius_px);
    v("max_center_disagreement_px", max_center_disagreement_px);
    v("center_window_min_zncc", center_window_min_zncc);
    v("max_disparity_gradient", max_disparity_gradient);
  }
};

// A rectified grey pair, CV_32FC1, the rig's image size plus a margin on every side.
struct RectifiedPair {
  cv::Mat left;
  cv::Mat right;
  // Where the rectified frame's pixel (0, 0) lies in these images (the margin): functions taking
  // rectified coordinates add it before sampling.
  cv::Point2d origin{0.0, 0.0};
  // Integral images (CV_32S, one row and column more) of the pixels that no source pixel maps
  // to, left and right; a window touching one is out of the image. Empty: every pixel is valid.
  cv::Mat left_invalid_sum, right_invalid_sum;
  // 255 where the left image shows content, at least a few pixels from its edge (corners are
  // looked for there: the edge of the black margin is the strongest corner of all). Empty: all.
  cv::Mat left_content;
  // Cubic B-spline coefficients of left and right (CV_32FC1, same size), for
  // SubpixelInterpolation::kCubicBSpline; PairRectifier fills them, ComputeSplineCoefficients()
  // does for a pair made by hand.
  cv::Mat left_spline, right_spline;

  void ComputeSplineCoefficients();
};

// The rectification maps of one rig (cv::initUndistortRectifyMap, float, about 15 MB at
// 1280x720), built once and applied to every pair of that rig with bilinear cv::remap. The
// images extend rig.options().refine_margin_px beyond the rectified frame on every side.
class PairRectifier {
 public:
  explicit PairRectifier(const StereoRig& rig);
  // Rectifies a grey pair (CV_8UC1, CV_16UC1 or CV_32FC1 of the rig's image size; InputError
  // otherwise), with the spline coefficients unless the pair is not refined with
  // cubic_bspline (they cost two prefilter passes). Thread-safe.
  RectifiedPair Rectify(const cv::Mat& left_gray, const cv::Mat& right_gray,
                        bool spline_coefficients = true) const;
  // Rectifies `right_gray` into pair->right again with its rows moved by `offset`
  // (pair->right(x, y) = right rectified (x, y + offset(x, y)): the right image then shares the
  // left image's rows), in one resampling from the original; updates the right validity sums and,
  // when the pair has them, the right spline coefficients. Thread-safe.
  void AlignRight(RectifiedPair* pair, const cv::Mat& right_gray, const RowOffset& offset) const;

 private:
  cv::Size size_;  // of the input images
  int margin_px_ = 0;
  cv::Mat left_x_, left_y_, right_x_, right_y_;
  cv::Mat left_invalid_sum_, right_invalid_sum_, left_content_;
};

// PairRectifier(rig).Rectify(left_gray, right_gray, spline_coefficients): for one pair of a rig.
RectifiedPair RectifyPair(const StereoRig& rig, const cv::Mat& left_gray, const cv::Mat& right_gray,
                          bool spline_coefficients = true);

struct SubpixelMatch {
  SubpixelStatus status = SubpixelStatus::kRefined;
  double disparity_px = 0.0;  // rectified x_left - x_right; the input disparity unless refined
  double vertical_offset_px = 0.0;  // rectified y_right - y_left found by Lucas-Kanade
  double zncc = 0.0;                // at the final disparity
};

// Refines the disparity of one match whose left point is `left_rect` (rectified pixels of the
// frame; pair.origin is added to sample the images). `disparity_gradient`: the change of the
// disparity per pixel along x and y over the window where it is known (a slanted floor), so that
// the right window is sheared to match; method lucas_kanade then keeps it, affine_lucas_kanade
// starts from it.
SubpixelMatch RefineDisparity(const RectifiedPair& pair, const cv::Point2d& left_rect,
                              double disparity_px, const SubpixelOptions& options,
                              cv::Vec2d disparity_gradient = {0, 0});

// The highest ZNCC of the left window of radius `radius_px` at `left_rect` against right windows
// at the whole disparities d in [d_min_px, d_max_px] farther than exclude_px from d_center_px,
// sheared by `disparity_gradient` and sampled by `interpolation` as in RefineDisparity; -1 where
// none is inside the image. A repeated pattern (a chessboard, a regular coral) correlates about
// as well one period away.
double BestZnccElsewhere(const RectifiedPair& pair, const cv::Point2d& left_rect, int radius_px,
                         double d_min_px, double d_max_px, double d_center_px, double exclude_px,
                         cv::Vec2d disparity_gradient, SubpixelInterpolation interpolation);

}  // namespace reefmesh
