#pragma once
// Geometric outlier removal for stereo matches (the paper's "outlier removal" step).
//
// Calibrated: stages run in this order, each on the matches the previous ones kept; each can be
// switched off and has its own threshold:
//   epipolar        |y_left - y_right| in rectified pixels
//   disparity_range x_left - x_right in rectified pixels within [min, max]
//   positive_depth  linear triangulation in front of both cameras
//   depth_range     depth in the left camera within [min, max] metres
//   reprojection    reprojection error of the linear triangulation (worse view), original pixels
//   subpixel        disparity refinement on the rectified pair (subpixel.h); a failure drops it
//   neighbours      disparity-gradient support: among the nearest kept matches in the left
//                   image, enough must agree, |d_i - d_j| <= max_disparity_gradient * |p_i - p_j|
// Uncalibrated: RANSAC on the fundamental matrix (cv::findFundamentalMat), then least-squares
// refits on the inliers.

#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "geometry/stereo_rig.h"
#include "geometry/subpixel.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// Kept, or the stage that dropped the match.
enum class MatchStatus {
  kKept,
  kEpipolar,
  kDisparityRange,
  kNegativeDepth,
  kDepthRange,
  kReprojection,
  kSubpixel,
  kFundamental,
  kNeighbours,
};
constexpr std::array<EnumName<MatchStatus>, 9> kMatchStatusNames{{
    {MatchStatus::kKept, "kept"},
    {MatchStatus::kEpipolar, "epipolar"},
    {MatchStatus::kDisparityRange, "disparity_range"},
    {MatchStatus::kNegativeDepth, "positive_depth"},
    {MatchStatus::kDepthRange, "depth_range"},
    {MatchStatus::kReprojection, "reprojection"},
    {MatchStatus::kSubpixel, "subpixel"},
    {MatchStatus::kFundamental, "fundamental"},
    {MatchStatus::kNeighbours, "neighbours"},
}};
constexpr std::span<const EnumName<MatchStatus>> EnumNames(MatchStatus) {
  return kMatchStatusNames;
}

struct GeometricFilterOptions {
  // Distance to the epipolar line: |y_left - y_right| in rectified pixels.
  bool use_epipolar = true;
  double max_epipolar_distance_px = 1.0;
  // Disparity x_left - x_right in rectified pixels.
  bool use_disparity_range = true;
  double min_disparity_px = 0.0;
  double max_disparity_px = 1000.0;
  // Linear triangulation in front of both cameras.
  bool use_positive_depth = true;
  // Depth (z in the left camera) of the linear triangulation, metres.
  bool use_depth_range = true;
  double min_depth_m = 0.1;
  double max_depth_m = 30.0;
  // Reprojection error of the linear triangulation, the worse of both views, original pixels.
  bool use_reprojection = true;
  double max_reprojection_error_px = 2.0;
  // Uncalibrated pairs: RANSAC on the fundamental matrix; distance to the epipolar line (pixels),
  // confidence and iteration limit.
  double fundamental_threshold_px = 1.0;
  double fundamental_confidence = 0.999;
  int fundamental_max_iterations = 2000;
  // Least-squares refits of F on the inliers after RANSAC, each followed by re-classification.
  int fundamental_refits = 2;
  // Sub-pixel disparity refinement (needs the rectified pair).
  SubpixelOptions subpixel;
  // Last stage: a match must be supported by its neighbours in the left image, i.e. enough of
  // its nearest kept matches obey the disparity-gradient limit with it (a lone wrong match
  // jumps in disparity; a surface, even a steep one, does not).
  bool use_neighbours = true;
  // How many nearest kept matches (rectified left positions) are asked (>= 1).
  int neighbour_count = 8;
  // Of those, how many must agree; fewer neighbours than this means all must agree (>= 1).
  int min_neighbour_support = 4;
  // Disparity-gradient limit |d_i - d_j| / |p_i - p_j| of agreeing neighbours (> 0).
  double max_disparity_gradient = 0.3;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("use_epipolar", use_epipolar);
    v("max_epipolar_distance_px", max_epipolar_distance_px);
    v("use_disparity_range", use_disparity_range);
    v("min_disparity_px", min_disparity_px);
    v("max_disparity_px", max_disparity_px);
    v("use_positive_depth", use_positive_depth);
    v("use_depth_range", use_depth_range);
    v("min_depth_m", min_depth_m);
    v("max_depth_m", max_depth_m);
    v("use_reprojection", use_reprojection);
    v("max_reprojection_error_px", max_reprojection_error_px);
    v("fundamental_threshold_px", fundamental_threshold_px);
    v("fundamental_confidence", fundamental_confidence);
    v("fundamental_max_iterations", fundamental_max_iterations);
    v("fundamental_refits", fundamental_refits);
    v("subpixel", subpixel);
    v("use_neighbours", use_neighbours);
    v("neighbour_count", neighbour_count);
    v("min_neighbour_support", min_neighbour_support);
    v("max_disparity_gradient", max_disparity_gradient);
  }
};

// Matches left after one stage ("input" first, then each stage that ran, by its status name).
struct FilterStage {
  std::string name;
  int remaining = 0;
};

struct GeometricFilterResult {
  std::vector<MatchStatus> status;  // one per input match
  // The matches in original pixels; right_px holds the refined position after sub-pixel
  // refinement (the left point never moves).
  std::vector<cv::Point2d> left_px;
  std::vector<cv::Point2d> right_px;
  // Per match, when sub-pixel refinement ran (else empty); kept matches have kRefined.
  std::vector<SubpixelMatch> subpixel;
  std::vector<FilterStage> stages;
  // Uncalibrated only: the RANSAC fundamental matrix (x_right^T F x_left = 0), zero if it failed.
  cv::Matx33d fundamental = cv::Matx33d::zeros();

  int num_kept() const;
  std::vector<int> kept_indices() const;
};

// Calibrated filters. `rectified` is required when options.subpixel.enabled (InputError if it is
// missing), ignored otherwise. Throws InputError for unequal lengths or options failing Check().
GeometricFilterResult FilterMatches(const StereoRig& rig, const std::vector<cv::Point2d>& left_px,
                                    const std::vector<cv::Point2d>& right_px,
                                    const GeometricFilterOptions& options,
                                    const RectifiedPair* rectified = nullptr);
GeometricFilterResult FilterMatches(const StereoRig& rig, const std::vector<cv::Point2f>& left_px,
                                    const std::vector<cv::Point2f>& right_px,
                                    const GeometricFilterOptions& options,
                                    const RectifiedPair* rectified = nullptr);

// Distance of a match to its epipolar lines under F (x_right^T F x_left = 0): the larger of the
// two point-to-line distances, pixels.
double EpipolarDistancePx(const cv::Matx33d& F, const cv::Point2d& left_px,
                          const cv::Point2d& right_px);

// Without calibration: RANSAC on the fundamental matrix. Fewer than 8 matches, or a RANSAC that
// finds no model, drops every match (status kFundamental) rather than throwing.
GeometricFilterResult FilterMatchesUncalibrated(const std::vector<cv::Point2d>& left_px,
                                                const std::vector<cv::Point2d>& right_px,
                                                const GeometricFilterOptions& options);

}  // namespace reefmesh
