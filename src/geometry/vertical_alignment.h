#pragma once
// The residual vertical misalignment of a rectified pair, fitted to the pair's own matches
// (VerticalAlignmentOptions in geometry/stereo_rig.h says why). SIFT locates a keypoint to a few
// tenths of a pixel in each image, without bias across rows, so a robust plane through the
// matches' row differences finds the misalignment to a few hundredths of a pixel; the sub-pixel
// stage then works on a right image resampled onto the left image's rows.

#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "geometry/stereo_rig.h"
#include "util/enum.h"

namespace reefmesh {

enum class VerticalAlignmentStatus {
  kDisabled,        // not estimated (option off, or no calibration)
  kTooFewMatches,   // fewer than min_matches matches to fit it to
  kBelowThreshold,  // fitted, smaller than min_correction_px everywhere: not corrected
  kScattered,       // smaller than min_offset_to_scatter x the rows' scatter: not corrected
  kApplied,         // fitted and corrected
};
constexpr std::array<EnumName<VerticalAlignmentStatus>, 5> kVerticalAlignmentStatusNames{{
    {VerticalAlignmentStatus::kDisabled, "disabled"},
    {VerticalAlignmentStatus::kTooFewMatches, "too_few_matches"},
    {VerticalAlignmentStatus::kBelowThreshold, "below_threshold"},
    {VerticalAlignmentStatus::kScattered, "scattered"},
    {VerticalAlignmentStatus::kApplied, "applied"},
}};
constexpr std::span<const EnumName<VerticalAlignmentStatus>> EnumNames(VerticalAlignmentStatus) {
  return kVerticalAlignmentStatusNames;
}

struct VerticalAlignment {
  VerticalAlignmentStatus status = VerticalAlignmentStatus::kDisabled;
  RowOffset row_offset;          // the fit; zero unless kBelowThreshold, kScattered or kApplied
  int candidates = 0;            // matches within max_offset_px of their row
  int inliers = 0;               // of those, the ones the final fit kept
  double residual_px = 0;        // robust standard deviation of the inliers about the fit
  double max_abs_offset_px = 0;  // largest |fitted offset| at the inliers
  bool applied() const { return status == VerticalAlignmentStatus::kApplied; }
};

// Fits the row offset (RowOffset: right y minus left y as a plane over the right point's x and
// the row) to matches given in rectified frame pixels. `scale_px`: each match's localisation
// scale (a keypoint's size: a coarse keypoint is located less precisely), weights 1 / scale^2;
// empty: equal weights. A slope is fitted only along a direction
// the matches spread over (options.min_spread_px), so a cluster of matches yields a constant.
// InputError for inputs of different lengths or options failing Check().
VerticalAlignment EstimateVerticalAlignment(const std::vector<cv::Point2d>& left_rect,
                                            const std::vector<cv::Point2d>& right_rect,
                                            const std::vector<double>& scale_px,
                                            const VerticalAlignmentOptions& options);

// Right rectified positions moved into the corrected right image: the same x, the row y' with
// y' + offset(x, y') = y.
std::vector<cv::Point2d> AlignRightRectified(const RowOffset& offset,
                                             const std::vector<cv::Point2d>& right_rect);

}  // namespace reefmesh
