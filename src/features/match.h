#pragma once
// Descriptor matching between a left and a right image: nearest neighbour by brute force or
// FLANN, then Lowe's ratio test and/or a mutual (cross) check, each switched on its own.
//
// The norm follows the descriptor type (L2 for CV_32F, Hamming for CV_8U); FLANN uses a
// randomised k-d forest for float descriptors and an LSH index for binary ones.

#include <array>
#include <opencv2/core/types.hpp>
#include <span>
#include <vector>

#include "features/detect.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class MatcherType { kBruteForce, kFlann };
constexpr std::array<EnumName<MatcherType>, 2> kMatcherTypeNames{{
    {MatcherType::kBruteForce, "brute_force"},
    {MatcherType::kFlann, "flann"},
}};
constexpr std::span<const EnumName<MatcherType>> EnumNames(MatcherType) {
  return kMatcherTypeNames;
}

struct MatchOptions {
  // Nearest-neighbour search: brute_force (exact) or flann (approximate, faster on many features).
  MatcherType matcher = MatcherType::kBruteForce;
  // Lowe's ratio test: keep a match only if best < ratio * second-best distance.
  bool ratio_test = true;
  // Ratio of the ratio test, in (0, 1]; smaller is stricter.
  double ratio = 0.8;
  // Mutual check: keep left i -> right j only if j's nearest left neighbour is i.
  bool cross_check = true;
  // FLANN k-d forest size for float descriptors (>= 1).
  int flann_trees = 4;
  // FLANN leaves visited per query; more is more exact and slower (>= 1).
  int flann_checks = 64;
  // FLANN LSH hash tables for binary descriptors (>= 1).
  int lsh_tables = 6;
  // FLANN LSH hash key length in bits (1 to 32).
  int lsh_key_size = 12;
  // FLANN LSH multi-probe level; 0 is plain LSH (>= 0).
  int lsh_multi_probe = 1;
  // With a calibration, compare each left keypoint only with the right keypoints near its
  // rectified epipolar line and inside the disparity range (filters.*_disparity_px); the ratio
  // test and mutual check then run among those candidates (brute force; matcher is not used).
  bool epipolar_guided = true;
  // Half height of that band around the epipolar line, rectified pixels (> 0). 3 rather than 2
  // lets the vertical alignment correct a calibration up to 3 px off (docs/pair.md, session 16).
  double guided_band_px = 3.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("matcher", matcher);
    v("ratio_test", ratio_test);
    v("ratio", ratio);
    v("cross_check", cross_check);
    v("flann_trees", flann_trees);
    v("flann_checks", flann_checks);
    v("lsh_tables", lsh_tables);
    v("lsh_key_size", lsh_key_size);
    v("lsh_multi_probe", lsh_multi_probe);
    v("epipolar_guided", epipolar_guided);
    v("guided_band_px", guided_band_px);
  }
};

// How many matches survive each step (a step that is off passes everything on).
struct MatchCounts {
  int left_features = 0;
  int right_features = 0;
  int nearest = 0;      // left features that found a nearest right neighbour
  int after_ratio = 0;  // ... that passed the ratio test
  int after_cross = 0;  // ... that also passed the mutual check (the returned matches)
};

struct MatchResult {
  // queryIdx indexes the left features, trainIdx the right; sorted by queryIdx.
  std::vector<cv::DMatch> matches;
  MatchCounts counts;
};

// Matches left features to right features. Either side empty gives no matches. Throws
// InputError if the descriptor types or lengths differ, descriptor rows do not equal the
// keypoint count, or the options fail Check().
MatchResult MatchFeatures(const Features& left, const Features& right, const MatchOptions& options);

// Where a right keypoint may lie for a left one, in rectified pixels: right j is a candidate of
// left i only if |y_l - y_r| <= options.guided_band_px and min_disparity_px <= x_l - x_r <=
// max_disparity_px. The positions come from the caller (the camera model lives in geometry).
struct EpipolarBand {
  std::span<const cv::Point2d> left_rect;   // one per left keypoint
  std::span<const cv::Point2d> right_rect;  // one per right keypoint
  double min_disparity_px = 0.0;
  double max_disparity_px = 1000.0;
};

// MatchFeatures restricted to the band: exact distances between candidates only, then the ratio
// test (best against second-best candidate) and the mutual check (the right keypoint's best left
// candidate), as options say. Cheaper than MatchFeatures, and it keeps matches the global ratio
// test rejects because of look-alikes elsewhere in the image. Throws InputError as MatchFeatures
// does, and when a position list does not have one entry per keypoint.
MatchResult MatchFeaturesInBand(const Features& left, const Features& right,
                                const EpipolarBand& band, const MatchOptions& options);

}  // namespace reefmesh
