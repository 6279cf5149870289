#include "features/match.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <opencv2/core/hal/hal.hpp>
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

// Descriptor types and lengths must agree for any distance to exist.
void CheckSameDescriptors(const Features& left, const Features& right) {
  if (left.descriptors.type() != right.descriptors.type() ||
      left.descriptors.cols != right.descriptors.cols) {
    throw InputError(
        "left and right descriptors differ: " + cv::typeToString(left.descriptors.type()) + " x " +
        std::to_string(left.descriptors.cols) + " vs " +
        cv::typeToString(right.descriptors.type()) + " x " +
        std::to_string(right.descriptors.cols));
  }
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
      CheckPositive("guided_band_px", guided_band_px),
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
  CheckSameDescriptors(left, right);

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

MatchResult MatchFeaturesInBand(const Features& left, const Features& right,
                                const EpipolarBand& band, const MatchOptions& options) {
  options.Check().ThrowIfInvalid();
  CheckFeatures(left, "left");
  CheckFeatures(right, "right");
  if (band.left_rect.size() != left.keypoints.size() ||
      band.right_rect.size() != right.keypoints.size()) {
    throw InputError("epipolar band: " + std::to_string(band.left_rect.size()) + "/" +
                     std::to_string(band.right_rect.size()) + " positions for " +
                     std::to_string(left.keypoints.size()) + "/" +
                     std::to_string(right.keypoints.size()) + " keypoints");
  }
  MatchResult result;
  result.counts.left_features = left.descriptors.rows;
  result.counts.right_features = right.descriptors.rows;
  if (left.descriptors.empty() || right.descriptors.empty()) return result;
  CheckSameDescriptors(left, right);

  // Right keypoints sorted by rectified row, so a band is one binary search away.
  const int num_right = right.descriptors.rows;
  std::vector<int> by_row(num_right);
  std::iota(by_row.begin(), by_row.end(), 0);
  std::sort(by_row.begin(), by_row.end(),
            [&](int a, int b) { return band.right_rect[a].y < band.right_rect[b].y; });
  std::vector<double> rows(num_right);
  for (int k = 0; k < num_right; ++k) rows[k] = band.right_rect[by_row[k]].y;

  const bool is_float = left.descriptors.depth() == CV_32F;
  const int length = left.descriptors.cols;
  auto distance = [&](int i, int j) -> float {
    if (is_float) {
      return std::sqrt(cv::hal::normL2Sqr_(left.descriptors.ptr<float>(i),
                                           right.descriptors.ptr<float>(j), length));
    }
    return static_cast<float>(cv::hal::normHamming(left.descriptors.ptr<uint8_t>(i),
                                                   right.descriptors.ptr<uint8_t>(j), length));
  };

  constexpr float kNone = std::numeric_limits<float>::infinity();
  std::vector<cv::DMatch> best_of_left(left.descriptors.rows, cv::DMatch(-1, -1, kNone));
  std::vector<float> second_of_left(left.descriptors.rows, kNone);
  // The band is symmetric, so the right keypoint's nearest left candidate comes from the same
  // candidate pairs.
  std::vector<int> best_left_of_right(num_right, -1);
  std::vector<float> best_left_distance(num_right, kNone);
  const double h = options.guided_band_px;
  for (int i = 0; i < left.descriptors.rows; ++i) {
    const cv::Point2d& pl = band.left_rect[i];
    auto first = std::lower_bound(rows.begin(), rows.end(), pl.y - h);
    auto last = std::upper_bound(rows.begin(), rows.end(), pl.y + h);
    for (auto it = first; it != last; ++it) {
      const int j = by_row[it - rows.begin()];
      const double disparity = pl.x - band.right_rect[j].x;
      if (disparity < band.min_disparity_px || disparity > band.max_disparity_px) continue;
      const float d = distance(i, j);
      if (d < best_of_left[i].distance) {
        second_of_left[i] = best_of_left[i].distance;
        best_of_left[i] = cv::DMatch(i, j, d);
      } else if (d < second_of_left[i]) {
        second_of_left[i] = d;
      }
      if (d < best_left_distance[j]) {
        best_left_distance[j] = d;
        best_left_of_right[j] = i;
      }
    }
  }

  for (const cv::DMatch& best : best_of_left) {
    if (best.trainIdx < 0) continue;
    ++result.counts.nearest;
    // A lone candidate has nothing to be confused with: the ratio test passes, as in
    // MatchFeatures.
    if (options.ratio_test && second_of_left[best.queryIdx] != kNone &&
        !(best.distance < options.ratio * second_of_left[best.queryIdx])) {
      continue;
    }
    ++result.counts.after_ratio;
    if (options.cross_check && best_left_of_right[best.trainIdx] != best.queryIdx) continue;
    ++result.counts.after_cross;
    result.matches.push_back(best);
  }
  return result;
}

}  // namespace reefmesh
