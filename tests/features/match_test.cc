#include "features/match.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>

#include "stereo_eval.h"

namespace reefmesh {
namespace {

cv::Mat Texture(int rows, int cols, uint64_t seed = 3) {
  cv::Mat noise(rows, cols, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat out;
  cv::GaussianBlur(noise, out, cv::Size(0, 0), 2.0);
  cv::normalize(out, out, 0, 255, cv::NORM_MINMAX);
  return out;
}

FeatureOptions OfType(FeatureType type) {
  FeatureOptions o;
  o.type = type;
  return o;
}

// Share of matches whose right keypoint sits at the left one plus `shift`, within 1 px times
// `level_scale` to the power of the keypoints' pyramid level (ORB reports integer positions of
// its pyramid level, so it cannot be more precise; detectors with subpixel refinement pass 1).
double ShareWithShift(const MatchResult& r, const Features& l, const Features& rt,
                      cv::Point2f shift, double level_scale = 1.0) {
  if (r.matches.empty()) return 0;
  int good = 0;
  for (const cv::DMatch& m : r.matches) {
    const cv::KeyPoint& a = l.keypoints[m.queryIdx];
    const cv::KeyPoint& b = rt.keypoints[m.trainIdx];
    const double tolerance = std::pow(level_scale, std::max(a.octave, b.octave));
    const cv::Point2f d = b.pt - a.pt - shift;
    if (std::abs(d.x) <= tolerance && std::abs(d.y) <= tolerance) ++good;
  }
  return static_cast<double>(good) / r.matches.size();
}

TEST(MatchFeaturesTest, RecoversTheShiftOfAShiftedCopy) {
  // Two crops of one texture: right(x, y) = left(x - 7, y - 3), so p_right = p_left + (7, 3).
  const cv::Mat big = Texture(300, 400);
  const cv::Mat left = big(cv::Rect(20, 20, 320, 240)).clone();
  const cv::Mat right = big(cv::Rect(13, 17, 320, 240)).clone();
  for (FeatureType type :
       {FeatureType::kSift, FeatureType::kOrb, FeatureType::kAkaze, FeatureType::kBrisk}) {
    const Features l = DetectFeatures(left, OfType(type));
    const Features r = DetectFeatures(right, OfType(type));
    for (MatcherType matcher : {MatcherType::kBruteForce, MatcherType::kFlann}) {
      MatchOptions o;
      o.matcher = matcher;
      o.cross_check = true;  // ratio test and mutual check together
      const MatchResult m = MatchFeatures(l, r, o);
      const std::string what = EnumToString(type) + "/" + EnumToString(matcher);
      EXPECT_GE(m.matches.size(), 50u) << what;
      const double level_scale = type == FeatureType::kOrb ? OrbOptions{}.scale_factor : 1.0;
      EXPECT_GE(ShareWithShift(m, l, r, {7, 3}, level_scale), 0.95)
          << what << " " << m.matches.size();
    }
  }
}

TEST(MatchFeaturesTest, DistanceUsesTheDescriptorsNorm) {
  const cv::Mat image = Texture(240, 320);
  const cv::Mat shifted = Texture(300, 400)(cv::Rect(0, 0, 320, 240)).clone();
  for (FeatureType type : {FeatureType::kSift, FeatureType::kOrb}) {
    const Features l = DetectFeatures(image, OfType(type));
    const Features r = DetectFeatures(shifted, OfType(type));
    MatchOptions o;
    o.ratio_test = false;
    o.cross_check = false;
    const MatchResult m = MatchFeatures(l, r, o);
    ASSERT_FALSE(m.matches.empty());
    const int norm = type == FeatureType::kSift ? cv::NORM_L2 : cv::NORM_HAMMING;
    for (size_t i = 0; i < m.matches.size(); i += 17) {
      const cv::DMatch& d = m.matches[i];
      EXPECT_NEAR(d.distance,
                  cv::norm(l.descriptors.row(d.queryIdx), r.descriptors.row(d.trainIdx), norm),
                  1e-3 * (1 + d.distance))
          << EnumToString(type);
    }
  }
}

class MatchFiltersTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // A real stereo pair: many ambiguous and one-sided features.
    const auto venus = testing::MiddleburyPairs()[1];
    left_ = new Features(DetectFeatures(testing::LoadGrey(venus.left, false), FeatureOptions{}));
    right_ = new Features(DetectFeatures(testing::LoadGrey(venus.right, false), FeatureOptions{}));
  }
  static void TearDownTestSuite() {
    delete left_;
    delete right_;
  }
  static MatchResult Run(bool ratio_test, double ratio, bool cross_check,
                         MatcherType matcher = MatcherType::kBruteForce) {
    MatchOptions o;
    o.ratio_test = ratio_test;
    o.ratio = ratio;
    o.cross_check = cross_check;
    o.matcher = matcher;
    return MatchFeatures(*left_, *right_, o);
  }
  static inline Features* left_ = nullptr;
  static inline Features* right_ = nullptr;
};

TEST_F(MatchFiltersTest, RatioAndCrossCheckRemoveMatchesInTheExpectedDirection) {
  ASSERT_GT(left_->keypoints.size(), 500u);
  const MatchResult none = Run(false, 0.8, false);
  EXPECT_EQ(none.counts.nearest, static_cast<int>(left_->keypoints.size()));
  EXPECT_EQ(none.counts.after_ratio, none.counts.nearest);
  EXPECT_EQ(none.counts.after_cross, none.counts.nearest);
  const MatchResult ratio = Run(true, 0.8, false);
  const MatchResult strict = Run(true, 0.6, false);
  const MatchResult cross = Run(false, 0.8, true);
  const MatchResult both = Run(true, 0.8, true);
  EXPECT_LT(ratio.matches.size(), none.matches.size());
  EXPECT_LT(strict.matches.size(), ratio.matches.size());
  EXPECT_LT(cross.matches.size(), none.matches.size());
  EXPECT_LT(both.matches.size(), ratio.matches.size());
  EXPECT_LE(both.matches.size(), cross.matches.size());
  // Each step is counted on what the previous one passed.
  EXPECT_EQ(both.counts.nearest, none.counts.nearest);
  EXPECT_EQ(both.counts.after_ratio, static_cast<int>(ratio.matches.size()));
  EXPECT_EQ(both.counts.after_cross, static_cast<int>(both.matches.size()));
  // The filters must buy accuracy.
  const cv::Mat gt = testing::LoadDisparity(testing::MiddleburyPairs()[1]);
  const double share_none = testing::ScoreMatches(none.matches, *left_, *right_, gt).share();
  const double share_both = testing::ScoreMatches(both.matches, *left_, *right_, gt).share();
  EXPECT_GT(share_both, share_none);
}

TEST_F(MatchFiltersTest, CrossCheckedMatchesAreOneToOneAndSorted) {
  for (MatcherType matcher : {MatcherType::kBruteForce, MatcherType::kFlann}) {
    const MatchResult m = Run(true, 0.8, true, matcher);
    ASSERT_FALSE(m.matches.empty());
    std::set<int> train;
    for (size_t i = 0; i < m.matches.size(); ++i) {
      EXPECT_TRUE(train.insert(m.matches[i].trainIdx).second) << EnumToString(matcher);
      if (i > 0) {
        EXPECT_LT(m.matches[i - 1].queryIdx, m.matches[i].queryIdx);
      }
    }
  }
}

TEST(MatchFeaturesTest, EmptySideGivesNoMatches) {
  const Features l = DetectFeatures(Texture(120, 160), FeatureOptions{});
  const Features empty;
  const MatchResult a = MatchFeatures(l, empty, MatchOptions{});
  EXPECT_TRUE(a.matches.empty());
  EXPECT_EQ(a.counts.left_features, static_cast<int>(l.keypoints.size()));
  EXPECT_TRUE(MatchFeatures(empty, l, MatchOptions{}).matches.empty());
}

TEST(MatchFeaturesTest, RejectsBrokenContracts) {
  const cv::Mat image = Texture(120, 160);
  const Features sift = DetectFeatures(image, FeatureOptions{});
  const Features orb = DetectFeatures(image, OfType(FeatureType::kOrb));
  EXPECT_THROW(MatchFeatures(sift, orb, MatchOptions{}), InputError);
  Features truncated = sift;
  truncated.keypoints.pop_back();
  EXPECT_THROW(MatchFeatures(truncated, sift, MatchOptions{}), InputError);
  MatchOptions bad;
  bad.ratio = 0;
  EXPECT_THROW(MatchFeatures(sift, sift, bad), InputError);
}

TEST(MatchOptionsTest, CheckNamesKeyAndValue) {
  EXPECT_TRUE(MatchOptions{}.Check().ok());
  MatchOptions o;
  o.ratio = 1.5;
  EXPECT_NE(o.Check().message().find("ratio = 1.5"), std::string::npos) << o.Check().message();
  o = {};
  o.lsh_key_size = 40;
  EXPECT_NE(o.Check().message().find("lsh_key_size = 40"), std::string::npos);
  o = {};
  o.flann_checks = 0;
  EXPECT_NE(o.Check().message().find("flann_checks = 0"), std::string::npos);
}

}  // namespace
}  // namespace reefmesh
