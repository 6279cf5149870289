#include "features/outlier_rule.h"

#include <cmath>
#include <string>

#include "util/status.h"

namespace reefmesh {

std::vector<double> MatchDistances(const std::vector<cv::DMatch>& matches,
                                   const std::vector<cv::KeyPoint>& left,
                                   const std::vector<cv::KeyPoint>& right,
                                   OutlierDistance distance) {
  std::vector<double> d;
  if (distance == OutlierDistance::kOff) return d;
  d.reserve(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    const cv::DMatch& m = matches[i];
    if (distance == OutlierDistance::kDescriptor) {
      d.push_back(m.distance);
      continue;
    }
    if (m.queryIdx < 0 || m.queryIdx >= static_cast<int>(left.size()) || m.trainIdx < 0 ||
        m.trainIdx >= static_cast<int>(right.size())) {
      throw InputError("match " + std::to_string(i) + " (" + std::to_string(m.queryIdx) + " -> " +
                       std::to_string(m.trainIdx) + ") is outside the keypoint lists (" +
                       std::to_string(left.size()) + " left, " + std::to_string(right.size()) +
                       " right)");
    }
    const cv::Point2f delta = left[m.queryIdx].pt - right[m.trainIdx].pt;
    d.push_back(std::hypot(static_cast<double>(delta.x), static_cast<double>(delta.y)));
  }
  return d;
}

OutlierRuleResult ApplyOutlierRule(const std::vector<cv::DMatch>& matches,
                                   const std::vector<cv::KeyPoint>& left,
                                   const std::vector<cv::KeyPoint>& right,
                                   const OutlierRuleOptions& options) {
  options.Check().ThrowIfInvalid();
  OutlierRuleResult result;
  if (options.distance == OutlierDistance::kOff || matches.empty()) {
    result.keep.assign(matches.size(), 1);
    result.kept = matches;
    return result;
  }
  const std::vector<double> d = MatchDistances(matches, left, right, options.distance);
  double sum = 0.0;
  for (double x : d) sum += x;
  result.mu = sum / static_cast<double>(d.size());
  result.keep.resize(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    result.keep[i] = d[i] > result.mu ? 0 : 1;
    if (result.keep[i]) result.kept.push_back(matches[i]);
  }
  return result;
}

}  // namespace reefmesh
