#pragma once
// Dense points from two images of one camera at two poses (motion stereo), by semi-global
// matching: the strip of a stereo pair's left image that the right camera never sees is seen
// again by the next pair's left camera, so the motion between pairs gives it depth.
//
// The two views are rectified for their relative pose (cv::stereoRectify; the motion along a
// transect is mostly along the image's y axis, so the rectified baseline is usually vertical) and
// turned so that the partner of a reference pixel lies left of it, which is what
// cv::StereoSGBM expects; every `sample_stride_px`-th matched pixel becomes a point in the
// reference camera's frame. No threads, no I/O.
#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

struct MotionStereoOptions {
  // Match consecutive pairs' left images and fuse their points where stereo has none.
  bool enabled = true;
  // Match at most this wide, pixels: wider images are scaled down to it (never up).
  int max_width_px = 640;
  // Smallest angle the baseline subtends at the middle of the depth range, degrees; shorter
  // motion is skipped (depth would be ill-posed).
  double min_parallax_deg = 4.0;
  // The disparity search spans the given depth range widened by this fraction on both ends.
  double depth_margin = 0.3;
  // Skip a pair of views whose search would need more disparities than this (very deep relief).
  int max_disparities = 256;
  // The rectified canvas grows to hold the whole reference image, up to this many times the
  // image's width and height (beyond, the rectified images are scaled down to fit).
  double max_canvas_scale = 1.5;
  // SGBM matching block side, pixels (odd); larger than the stereo's 5, as the views differ more.
  int block_size = 11;
  // SGBM uniqueness margin, percent.
  int uniqueness_ratio = 20;
  // Speckle filter: connected disparity regions smaller than this many pixels are dropped...
  int speckle_window_px = 100;
  // ...where neighbours differ by at most this many disparity pixels.
  int speckle_range_px = 2;
  // Largest left-right disparity disagreement, pixels at the matching resolution.
  int max_lr_difference_px = 1;
  // OpenCV's 3-path SGBM (MODE_SGBM_3WAY), which runs on OpenCV's threads, instead of 5 paths:
  // the map stage is serial, so this shortens it on a multi-core machine.
  bool three_way = false;
  // Keep one point per this many pixels in each direction of the matching resolution.
  int sample_stride_px = 2;
  // Reference pixels nearer the start of the other view's content in their rectified row than
  // this percentile of the row's disparities are dropped: their partner is outside that view,
  // and SGBM gives them a false, too-deep match.
  double edge_disparity_percentile = 90;
  // Where the reference image's stereo dense points give a depth (their mean over a cell of
  // agreement_cell_px), a point farther than this fraction of that depth from it is not fused (a
  // wrong match of either); 0 fuses it anyway.
  double max_stereo_disagreement = 0.03;
  // Side of those cells, pixels at the matching size.
  int agreement_cell_px = 4;
  // Where no stereo dense point lies in its cell (the left strip the right camera misses), a
  // point farther than this fraction of depth from the median depth of the support_count stereo
  // dense points nearest to it is not fused; 0 fuses it anyway.
  double max_support_disagreement = 0.05;
  // Stereo dense points whose median depth that check takes.
  int support_count = 5;
  // > 0: fuse a point only if its cell (this many pixels square at the matching size) holds no
  // stereo dense point, so motion stereo only fills stereo's gaps; 0: fuse it there too (checked
  // as above: its longer baseline makes it the more accurate one; docs/map.md).
  int fill_cell_px = 0;
  // Fusion weight of one point (the map's dense_weight is that of a stereo dense point).
  double weight = 0.25;
  // Match each pair's left image against a pair behind it too, not only one ahead (a segment's
  // last pairs, with none ahead, always use one behind).
  bool both_neighbours = false;
  // A partner is the nearest of this many pairs ahead (or behind) whose motion suffices
  // (min_parallax_deg): turbid dives, where the selector often loses tracking, select pairs a few
  // frames apart. 1 takes the neighbours only.
  int partner_search_pairs = 4;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("max_width_px", max_width_px);
    v("min_parallax_deg", min_parallax_deg);
    v("depth_margin", depth_margin);
    v("max_disparities", max_disparities);
    v("max_canvas_scale", max_canvas_scale);
    v("block_size", block_size);
    v("uniqueness_ratio", uniqueness_ratio);
    v("speckle_window_px", speckle_window_px);
    v("speckle_range_px", speckle_range_px);
    v("max_lr_difference_px", max_lr_difference_px);
    v("three_way", three_way);
    v("sample_stride_px", sample_stride_px);
    v("edge_disparity_percentile", edge_disparity_percentile);
    v("max_stereo_disagreement", max_stereo_disagreement);
    v("agreement_cell_px", agreement_cell_px);
    v("max_support_disagreement", max_support_disagreement);
    v("support_count", support_count);
    v("fill_cell_px", fill_cell_px);
    v("weight", weight);
    v("both_neighbours", both_neighbours);
    v("partner_search_pairs", partner_search_pairs);
  }
};

// The size images are matched at for a camera of `image_size`.
cv::Size MotionStereoSize(cv::Size image_size, const MotionStereoOptions& options);

// Whether a motion of `baseline_m` subtends at least options.min_parallax_deg at the middle of
// [min_depth_m, max_depth_m]: shorter motion gives ComputeMotionStereo kShortBaseline.
bool MotionBaselineSuffices(double baseline_m, double min_depth_m, double max_depth_m,
                            const MotionStereoOptions& options);

enum class MotionStereoStatus {
  kOk,                  // matched (the point list may still be empty)
  kShortBaseline,       // the motion subtends less than min_parallax_deg
  kTooManyDisparities,  // the depth range needs more than max_disparities
};
constexpr std::array<EnumName<MotionStereoStatus>, 3> kMotionStereoStatusNames{{
    {MotionStereoStatus::kOk, "ok"},
    {MotionStereoStatus::kShortBaseline, "short_baseline"},
    {MotionStereoStatus::kTooManyDisparities, "too_many_disparities"},
}};
constexpr std::span<const EnumName<MotionStereoStatus>> EnumNames(MotionStereoStatus) {
  return kMotionStereoStatusNames;
}

struct MotionStereoPoints {
  MotionStereoStatus status = MotionStereoStatus::kOk;
  std::vector<cv::Vec3f> points_in_ref;  // metres, reference camera frame
  std::vector<cv::Vec3b> colors;         // BGR of the reference colour image
  std::vector<cv::Point2f> ref_px;       // original (distorted) reference pixel, matching size
};

// Both cameras are the one camera of intrinsics `K` and distortion `D` for images of
// `image_size`; `ref_gray`/`other_gray` (8-bit grey) and `ref_color` (grey or BGR) are those
// images at MotionStereoSize. `other_from_ref`: X_other = R * X_ref + t, metres. Depth is
// searched over [min_depth_m, max_depth_m] widened by the margin. Throws InputError for bad
// options, image sizes or depth range.
MotionStereoPoints ComputeMotionStereo(const cv::Mat& ref_gray, const cv::Mat& ref_color,
                                       const cv::Mat& other_gray, const cv::Matx33d& K,
                                       const std::vector<double>& D, cv::Size image_size,
                                       const cv::Matx33d& R, const cv::Vec3d& t, double min_depth_m,
                                       double max_depth_m, const MotionStereoOptions& options);

// What the check against the reference pair's stereo dense points says of a motion-stereo point.
enum class MotionPointStatus {
  kFused,             // agrees (or nothing to check it against): fuse it
  kOutside,           // its pixel lies outside the reference image
  kStereoCovered,     // fill_cell_px: stereo has a depth in its cell, so it is not needed
  kStereoDisagrees,   // farther than max_stereo_disagreement from its cell's stereo depth
  kSupportDisagrees,  // no stereo depth in its cell; farther than max_support_disagreement from
                      // the median of the support_count nearest stereo points
};

// The stereo dense points of a reference image, to check its motion-stereo points against:
// `stereo_px` at the matching size (pixel centres as in MotionStereoPoints::ref_px), depths in
// metres, `size` the matching size. Cells are fill_cell_px (or agreement_cell_px) square. Throws
// InputError for options failing Check() or lists of different lengths.
class MotionStereoCheck {
 public:
  MotionStereoCheck(const std::vector<cv::Point2f>& stereo_px,
                    const std::vector<float>& stereo_depth_m, cv::Size size,
                    const MotionStereoOptions& options);
  MotionPointStatus Check(const cv::Point2f& ref_px, double depth_m) const;

 private:
  MotionStereoOptions options_;
  int cell_px_ = 1;
  cv::Mat depth_sum_, depth_count_;  // per cell: stereo depth sum (CV_64F) and count (CV_32S)
  cv::Mat support_depth_;            // per cell: median depth of the nearest stereo points
};

}  // namespace reefmesh
