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

// Hand-made features: one keypoint per position, descriptor rows as given (CV_32F).
Features MakeFeatures(const std::vector<cv::Point2f>& positions,
                      const std::vector<std::vector<float>>& descriptors) {
  Features f;
  for (const cv::Point2f& p : positions) f.keypoints.emplace_back(p, 4.0f);
  f.descriptors = cv::Mat(static_cast<int>(descriptors.size()), 2, CV_32F);
  for (size_t i = 0; i < descriptors.size(); ++i) {
    f.descriptors.at<float>(static_cast<int>(i), 0) = descriptors[i][0];
    f.descriptors.at<float>(static_cast<int>(i), 1) = descriptors[i][1];
  }
  return f;
}

std::vector<cv::Point2d> Positions(const Features& f) {
  std::vector<cv::Point2d> p;
  for (const cv::KeyPoint& k : f.keypoints) p.emplace_back(k.pt);
  return p;
}

TEST(MatchFeaturesInBandTest, OnlyCandidatesInTheBandAndDisparityRangeAreCompared) {
  // Left 0 at row 100: its exact descriptor twin sits 5 rows away (outside a 2 px band); inside
  // the band are a far descriptor at disparity 20 and a near one at negative disparity.
  const Features left = MakeFeatures({{200, 100}}, {{0, 0}});
  const Features right =
      MakeFeatures({{180, 105}, {180, 101}, {210, 100}}, {{0, 0}, {3, 0}, {1, 0}});
  const std::vector<cv::Point2d> lp = Positions(left), rp = Positions(right);
  MatchOptions o;
  o.ratio_test = false;
  const MatchResult r = MatchFeaturesInBand(left, right, {lp, rp, 0.0, 1000.0}, o);
  ASSERT_EQ(r.matches.size(), 1u);
  EXPECT_EQ(r.matches[0].trainIdx, 1);
  EXPECT_FLOAT_EQ(r.matches[0].distance, 3.0f);
  // Allowing negative disparities brings the nearer candidate in.
  const MatchResult negative = MatchFeaturesInBand(left, right, {lp, rp, -50.0, 1000.0}, o);
  ASSERT_EQ(negative.matches.size(), 1u);
  EXPECT_EQ(negative.matches[0].trainIdx, 2);
  // A band wide enough for the twin finds it.
  o.guided_band_px = 6;
  const MatchResult wide = MatchFeaturesInBand(left, right, {lp, rp, 0.0, 1000.0}, o);
  ASSERT_EQ(wide.matches.size(), 1u);
  EXPECT_EQ(wide.matches[0].trainIdx, 0);
}

TEST(MatchFeaturesInBandTest, RatioTestIgnoresLookAlikesOutsideTheBand) {
  // Right 0 is the true match in the band; right 1 is a look-alike 50 rows away that makes the
  // global ratio test fail.
  const Features left = MakeFeatures({{300, 50}}, {{0, 0}});
  const Features right = MakeFeatures({{280, 50.5f}, {280, 100}}, {{1, 0}, {0, 1.1f}});
  const std::vector<cv::Point2d> lp = Positions(left), rp = Positions(right);
  const MatchOptions o;
  EXPECT_TRUE(MatchFeatures(left, right, o).matches.empty());
  const MatchResult r = MatchFeaturesInBand(left, right, {lp, rp, 0.0, 1000.0}, o);
  ASSERT_EQ(r.matches.size(), 1u);
  EXPECT_EQ(r.matches[0].trainIdx, 0);
  // Two look-alikes inside the band are ambiguous.
  const Features crowded = MakeFeatures({{280, 50.5f}, {250, 49}}, {{1, 0}, {0, 1.1f}});
  const std::vector<cv::Point2d> cp = Positions(crowded);
  const MatchResult a = MatchFeaturesInBand(left, crowded, {lp, cp, 0.0, 1000.0}, o);
  EXPECT_TRUE(a.matches.empty());
  EXPECT_EQ(a.counts.nearest, 1);
  EXPECT_EQ(a.counts.after_ratio, 0);
}

TEST(MatchFeaturesInBandTest, CrossCheckUsesTheRightKeypointsBandCandidates) {
  // Both left keypoints want right 0; left 1 is nearer in descriptor space, so left 0 loses.
  const Features left = MakeFeatures({{100, 10}, {120, 11}}, {{0, 0}, {2, 0}});
  const Features right = MakeFeatures({{90, 10}}, {{1.8f, 0}});
  const std::vector<cv::Point2d> lp = Positions(left), rp = Positions(right);
  MatchOptions o;
  o.cross_check = true;
  const MatchResult r = MatchFeaturesInBand(left, right, {lp, rp, 0.0, 1000.0}, o);
  ASSERT_EQ(r.matches.size(), 1u);
  EXPECT_EQ(r.matches[0].queryIdx, 1);
  EXPECT_EQ(r.counts.after_ratio, 2);
  EXPECT_EQ(r.counts.after_cross, 1);
}

TEST(MatchFeaturesInBandTest, UnboundedBandEqualsBruteForce) {
  const cv::Mat image = Texture(200, 260);
  cv::Mat shifted;
  cv::warpAffine(image, shifted, cv::Matx23d(1, 0, -7, 0, 1, 0), image.size(), cv::INTER_LINEAR,
                 cv::BORDER_REFLECT);
  for (FeatureType type : {FeatureType::kSift, FeatureType::kOrb}) {
    const Features l = DetectFeatures(image, OfType(type));
    const Features r = DetectFeatures(shifted, OfType(type));
    MatchOptions o;
    o.cross_check = true;
    o.guided_band_px = 1e9;
    const MatchResult brute = MatchFeatures(l, r, o);
    const MatchResult band = MatchFeaturesInBand(l, r, {Positions(l), Positions(r), -1e9, 1e9}, o);
    ASSERT_GT(brute.matches.size(), 20u);
    EXPECT_EQ(band.counts.after_ratio, brute.counts.after_ratio);
    ASSERT_EQ(band.matches.size(), brute.matches.size());
    for (size_t k = 0; k < brute.matches.size(); ++k) {
      EXPECT_EQ(band.matches[k].queryIdx, brute.matches[k].queryIdx);
      EXPECT_EQ(band.matches[k].trainIdx, brute.matches[k].trainIdx);
      EXPECT_NEAR(band.matches[k].distance, brute.matches[k].distance, 1e-3);
    }
  }
}

TEST(MatchFeaturesInBandTest, RejectsPositionListsOfTheWrongLength) {
  const Features l = MakeFeatures({{1, 1}, {2, 2}}, {{0, 0}, {1, 1}});
  const std::vector<cv::Point2d> one{{1, 1}};
  const std::vector<cv::Point2d> two = Positions(l);
  EXPECT_THROW(MatchFeaturesInBand(l, l, {one, two, 0.0, 10.0}, MatchOptions{}), InputError);
  EXPECT_THROW(MatchFeaturesInBand(l, l, {two, one, 0.0, 10.0}, MatchOptions{}), InputError);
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
  o = {};
  o.guided_band_px = 0;
  EXPECT_NE(o.Check().message().find("guided_band_px = 0"), std::string::npos);
}

}  // namespace
}  // namespace reefmesh
