#pragma once
// Dense points of a rectified stereo pair by semi-global matching (OpenCV StereoSGBM), to fill
// the seafloor between the sparse features.
//
// The pair is rectified at a reduced resolution (the maps are built once per rig), matched with
// a left-right consistency check, a uniqueness margin and speckle filtering, and every
// `sample_stride_px`-th pixel with a valid disparity becomes a point in the left camera frame.
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "geometry/stereo_rig.h"
#include "util/status.h"

namespace reefmesh {

struct DenseStereoOptions {
  // Compute dense points and fuse them into the map.
  bool enabled = true;
  // Match at most this wide, pixels: wider pairs are scaled down to it (never up), so the cost and
  // the point density per image do not depend on the camera's resolution.
  int max_width_px = 640;
  // Nearest depth searched, metres (sets SGBM's largest disparity).
  double min_depth_m = 0.7;
  // Farthest depth searched, metres (sets SGBM's smallest disparity).
  double max_depth_m = 6.0;
  // SGBM matching block side, pixels (odd).
  int block_size = 5;
  // SGBM uniqueness margin, percent: the best cost must beat the second best by this much.
  int uniqueness_ratio = 10;
  // Block side and uniqueness margin for pairs reconstructed with marine snow suppressed
  // (enhance.snow): dim, noisy water needs larger blocks and a stricter margin.
  int snow_block_size = 11;
  int snow_uniqueness_ratio = 25;
  // Speckle filter: connected disparity regions smaller than this many pixels are dropped...
  int speckle_window_px = 100;
  // ...where neighbours differ by at most this many disparity pixels.
  int speckle_range_px = 2;
  // Largest left-right disparity disagreement, pixels at the matching resolution.
  int max_lr_difference_px = 1;
  // Keep one point per this many pixels in each direction of the matching resolution.
  int sample_stride_px = 2;
  // Left pixels closer to the left edge than this percentile of their row's disparities are
  // dropped: the right camera does not see them, and SGBM gives them a false, too-far match.
  double edge_disparity_percentile = 90;
  // Search only the depths of the pair's own stereo points (their 2nd to 98th percentile, widened
  // by this fraction either way) when it has at least points_bound_min_points of them; < 0 (the
  // default) keeps min_depth_m..max_depth_m. Measured and not adopted: on the clear dives it
  // raised completeness 0.909 -> 0.913 but the median error 4.68 -> 5.00 mm (docs/map.md).
  double points_depth_margin = -1;
  int points_bound_min_points = 20;
  // A dense disparity farther than this many pixels (matching resolution) from the median
  // disparity of the pair's points_support_count stereo points nearest to it is dropped: in
  // turbid water SGBM locks onto noise and snow over whole patches that the speckle filter keeps
  // (1.5-6 % of a turbid pair's samples off by over 15 cm); <= 0 turns the check off.
  double max_points_disagreement_px = 2.5;
  // The same for pairs reconstructed with marine snow suppressed, whose SGBM is noisier.
  double snow_max_points_disagreement_px = 1.0;
  // Stereo points whose median disparity a dense pixel is checked against; a pair with fewer
  // points is not checked.
  int points_support_count = 5;
  // The nearest points are found once per cell of this side, pixels at the matching resolution.
  int points_support_cell_px = 8;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("max_width_px", max_width_px);
    v("min_depth_m", min_depth_m);
    v("max_depth_m", max_depth_m);
    v("block_size", block_size);
    v("uniqueness_ratio", uniqueness_ratio);
    v("snow_block_size", snow_block_size);
    v("snow_uniqueness_ratio", snow_uniqueness_ratio);
    v("speckle_window_px", speckle_window_px);
    v("speckle_range_px", speckle_range_px);
    v("max_lr_difference_px", max_lr_difference_px);
    v("sample_stride_px", sample_stride_px);
    v("edge_disparity_percentile", edge_disparity_percentile);
    v("points_depth_margin", points_depth_margin);
    v("points_bound_min_points", points_bound_min_points);
    v("max_points_disagreement_px", max_points_disagreement_px);
    v("snow_max_points_disagreement_px", snow_max_points_disagreement_px);
    v("points_support_count", points_support_count);
    v("points_support_cell_px", points_support_cell_px);
  }
};

struct DensePoints {
  std::vector<cv::Vec3f> points_in_left;  // metres, left camera frame
  std::vector<cv::Vec3b> colors;          // BGR from the original left image
  std::vector<cv::Point2f> left_px;       // original (distorted) left pixel of each point
  cv::Mat disparity16;                    // SGBM disparity x 16 at the matching resolution
  int min_disparity = 0;                  // of the search: disparity16 <= 16 x this is invalid
  int64_t unsupported_px = 0;             // matched pixels dropped by max_points_disagreement_px
};

// The semi-global matching settings stereo and motion stereo share.
struct SgbmSettings {
  int block_size = 5;            // matching block side, pixels (odd)
  int uniqueness_ratio = 10;     // percent margin of the best cost over the second best
  int speckle_window_px = 100;   // smaller connected disparity regions are dropped...
  int speckle_range_px = 2;      // ...where neighbours differ by at most this much
  int max_lr_difference_px = 1;  // left-right consistency, pixels
  bool three_way = false;        // OpenCV's MODE_SGBM_3WAY (3 paths, parallel) instead of 5 paths
};

// Disparity x 16 of 8-bit grey `left` against `right` (same size) searched over [min_disparity,
// min_disparity + num_disparities). SGBM leaves the first min + num columns unmatched; both
// images are padded on the left so that every pixel whose partner lies inside `right` is matched.
cv::Mat PaddedSgbmDisparity16(const cv::Mat& left, const cv::Mat& right, int min_disparity,
                              int num_disparities, const SgbmSettings& settings);

// Element floor(q (n - 1)) of `depths_m` (reordered) for q = lo and q = hi in [0, 1]: the depth
// range of a pair's points that bounds a search. `depths_m` must not be empty.
std::pair<double, double> DepthQuantiles(std::vector<double>& depths_m, double lo, double hi);

// Element min(n - 1, floor(percentile / 100 n)) of a row's valid disparities (reordered): the
// row-edge rule of stereo and motion stereo. `valid` must not be empty.
int16_t RowDisparityPercentile(std::vector<int16_t>& valid, double percentile);

// Per cell of a grid of `cell_px` squares over `size` (CV_32F, ceil(size / cell_px) cells), the
// median of the `count` `values` whose `px` lie nearest the cell's centre (the mean of the middle
// two for even `count`); empty with fewer than `count` points. The stereo points' disparity that
// dense matches are checked against.
cv::Mat NearestPointsMedianGrid(const std::vector<cv::Point2f>& px,
                                const std::vector<float>& values, cv::Size size, int cell_px,
                                int count);

// Pixels of `content` (255 on image content, 0 off it) whose whole matching block, one pixel
// more as bilinear resampling blends the last content pixel, lies on content.
cv::Mat BlockInsideContent(const cv::Mat& content, int block_size);

class DenseStereo {
 public:
  // Throws InputError for options failing Check().
  DenseStereo(const StereoRig& rig, const DenseStereoOptions& options);

  // `left_gray`/`right_gray`: 8-bit grey images to match (enhanced or not) of the rig's size;
  // `left_color`: the original left image for colours (grey or BGR); `points_in_left`: the
  // pair's stereo points (left camera frame, metres), which bound the search
  // (points_depth_margin) and check the dense disparities (max_points_disagreement_px);
  // `right_row_offset`: the pair's residual vertical misalignment (full-resolution rectified
  // pixels, VerticalAlignment), removed from the right image before matching. Thread-safe.
  DensePoints Compute(const cv::Mat& left_gray, const cv::Mat& right_gray,
                      const cv::Mat& left_color, const std::vector<cv::Vec3d>& points_in_left = {},
                      const RowOffset& right_row_offset = {}) const;

  // Points in the left camera frame at original left pixels, from the disparity map of Compute
  // (nearest valid disparity); NaN where there is none.
  std::vector<cv::Vec3f> PointsAtLeftPixels(const DensePoints& dense,
                                            const std::vector<cv::Point2f>& left_px) const;

 private:
  // NearestPointsMedianGrid of the stereo points' disparity x 16 over the rectified left image
  // of `size` (matching resolution); empty when the check is off or the points too few.
  cv::Mat SupportDisparity16(const std::vector<cv::Vec3d>& points_in_left, cv::Size size) const;

  DenseStereoOptions options_;
  double scale_ = 1.0;  // matching resolution / recorded resolution
  cv::Matx33d left_from_rect_;
  double focal_px_ = 0, cx_px_ = 0, cy_px_ = 0, baseline_m_ = 0;  // at the matching resolution
  int min_disparity_ = 0, num_disparities_ = 16;
  cv::Size size_;
  cv::Mat map_lx_, map_ly_, map_rx_, map_ry_;  // original -> rectified, matching resolution
  // Rectified pixels whose whole matching block lies on image content (not on the black border
  // that undistortion leaves, nor beyond the image edge): SGBM is biased where a block is not.
  cv::Mat block_inside_left_, block_inside_right_;
  StereoRig rig_;
};

}  // namespace reefmesh
