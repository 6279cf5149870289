#include "features/match.h"

#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {

cv::Ptr<cv::DescriptorMatcher> MakeMatcher(int descriptor_depth, const MatchOptions& o) {
  if (o.matcher == MatcherType::kBruteForce) {
    // Cross checking is done here, not by BFMatcher, so that it combines with the ratio test.
    return cv::BFMatcher::create(descriptor_depth == CV_32F ? cv::NORM_L2 : cv::NORM_HAMMING,
                                 /*crossCheck=*/false);
  }
  if (descriptor_depth == CV_32F) {
    return cv::makePtr<cv::FlannBasedMatcher>(
        cv::makePtr<cv::flann::KDTreeIndexParams>(o.flann_trees),
        cv::makePtr<cv::flann::SearchParams>(o.flann_checks));
  }
  return cv::makePtr<cv::FlannBasedMatcher>(
      cv::makePtr<cv::flann::LshIndexParams>(o.lsh_tables, o.lsh_key_size, o.lsh_multi_probe),
      cv::makePtr<cv::flann::SearchParams>(o.flann_checks));
}

void CheckFeatures(const Features& f, const char* side) {
  if (f.descriptors.rows != static_cast<int>(f.keypoints.size())) {
    throw InputError(std::string(side) + " features: " + std::to_string(f.keypoints.size()) +
                     " keypoints but " + std::to_string(f.descriptors.rows) + " descriptor rows");
  }
  if (!f.descriptors.empty()) DescriptorNorm(f.descriptors);  // throws on an unusable type
}

}  // namespace

Status MatchOptions::Check() const {
  if (!(ratio > 0.0 && ratio <= 1.0)) {
    return Status::Invalid("ratio = " + FormatValue(ratio) + ": must be in (0, 1]");
  }
  return FirstError({
      CheckAtLeast("flann_trees", flann_trees, 1),
      CheckAtLeast("flann_checks", flann_checks, 1),
      CheckAtLeast("lsh_tables", lsh_tables, 1),
      CheckRange("lsh_key_size", lsh_key_size, 1, 32),
      CheckAtLeast("lsh_multi_probe", lsh_multi_probe, 0),
  });
}

MatchResult MatchFeatures(const Features& left, const Features& right,
                          const MatchOptions& options) {
  options.Check().ThrowIfInvalid();
  CheckFeatures(left, "left");
  CheckFeatures(right, "right");
  MatchResult result;
  result.counts.left_features = left.descriptors.rows;
  result.counts.right_features = right.descriptors.rows;
  if (left.descriptors.empty() || right.descriptors.empty()) return result;
  if (left.descriptors.type() != right.descriptors.type() ||
      left.descriptors.cols != right.descriptors.cols) {
    throw InputError(
        "left and right descriptors differ: " + cv::typeToString(left.descriptors.type()) + " x " +
        std::to_string(left.descriptors.cols) + " vs " +
        cv::typeToString(right.descriptors.type()) + " x " +
        std::to_string(right.descriptors.cols));
  }

  const int depth = left.descriptors.depth();
  cv::Ptr<cv::DescriptorMatcher> forward = MakeMatcher(depth, options);
  std::vector<std::vector<cv::DMatch>> knn;
  forward->knnMatch(left.descriptors, right.descriptors, knn, options.ratio_test ? 2 : 1);

  std::vector<int> backward_best;
  if (options.cross_check) {
    cv::Ptr<cv::DescriptorMatcher> backward = MakeMatcher(depth, options);
    std::vector<std::vector<cv::DMatch>> back;
    backward->knnMatch(right.descriptors, left.descriptors, back, 1);
    backward_best.assign(right.descriptors.rows, -1);
    for (const auto& b : back) {
      if (!b.empty()) backward_best[b[0].queryIdx] = b[0].trainIdx;
    }
  }

  for (const auto& candidates : knn) {
    // FLANN's LSH may find no neighbour at all, or only one.
    if (candidates.empty()) continue;
    ++result.counts.nearest;
    const cv::DMatch& best = candidates[0];
    // Without a second neighbour there is nothing to be ambiguous with: the test passes.
    if (options.ratio_test && candidates.size() >= 2 &&
        !(best.distance < options.ratio * candidates[1].distance)) {
      continue;
    }
    ++result.counts.after_ratio;
    if (options.cross_check && backward_best[best.trainIdx] != best.queryIdx) continue;
    ++result.counts.after_cross;
    result.matches.push_back(best);
  }
  return result;
}

}  // namespace reefmesh
