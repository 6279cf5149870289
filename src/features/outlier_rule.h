#pragma once
// The paper's outlier rule (Andono et al.): with d_i the distance of match i and mu the mean of
// d over all matches, drop every match with d_i > mu (matches at exactly mu are kept).
//
// The paper does not say which distance. Two readings are offered:
//   descriptor: d_i is the descriptor distance of the match (DMatch::distance);
//   pixel:      d_i is the Euclidean displacement |p_left - p_right| between the keypoints.
// See docs/features.md for the measurement behind the default.

#include <array>
#include <cstdint>
#include <opencv2/core/types.hpp>
#include <span>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class OutlierDistance { kOff, kDescriptor, kPixel };
constexpr std::array<EnumName<OutlierDistance>, 3> kOutlierDistanceNames{{
    {OutlierDistance::kOff, "off"},
    {OutlierDistance::kDescriptor, "descriptor"},
    {OutlierDistance::kPixel, "pixel"},
}};
constexpr std::span<const EnumName<OutlierDistance>> EnumNames(OutlierDistance) {
  return kOutlierDistanceNames;
}

struct OutlierRuleOptions {
  // Which distance the mean rule uses: off, descriptor (DMatch distance), pixel (displacement).
  OutlierDistance distance = OutlierDistance::kDescriptor;

  Status Check() const { return Status::Ok(); }
  template <typename V>
  void Visit(V& v) {
    v("distance", distance);
  }
};

struct OutlierRuleResult {
  // keep[i] is 1 if matches[i] survives, else 0; same length as the input.
  std::vector<uint8_t> keep;
  // The surviving matches, in input order.
  std::vector<cv::DMatch> kept;
  // The mean distance used as the threshold; 0 when the rule is off or there are no matches.
  double mu = 0.0;
};

// The distance d_i of each match under `distance` (empty for off). Throws InputError if a match
// indexes outside the keypoint lists (pixel reading).
std::vector<double> MatchDistances(const std::vector<cv::DMatch>& matches,
                                   const std::vector<cv::KeyPoint>& left,
                                   const std::vector<cv::KeyPoint>& right,
                                   OutlierDistance distance);

// Applies the mean rule. queryIdx indexes `left`, trainIdx `right` (only the pixel reading reads
// the keypoints). Throws InputError for an index out of range.
OutlierRuleResult ApplyOutlierRule(const std::vector<cv::DMatch>& matches,
                                   const std::vector<cv::KeyPoint>& left,
                                   const std::vector<cv::KeyPoint>& right,
                                   const OutlierRuleOptions& options);

}  // namespace reefmesh
