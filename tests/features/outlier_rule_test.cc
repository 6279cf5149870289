#include "features/outlier_rule.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "features/detect.h"
#include "features/match.h"
#include "stereo_eval.h"
#include "util/options_io.h"

namespace reefmesh {
namespace {

// Four matches whose descriptor distances (1, 2, 3, 10; mean 4) and pixel displacements
// (5, 0, 10, 1; mean 4) single out different survivors.
struct HandMade {
  std::vector<cv::KeyPoint> left = {{10, 10, 1}, {20, 20, 1}, {30, 30, 1}, {40, 40, 1}};
  std::vector<cv::KeyPoint> right = {{13, 14, 1}, {20, 20, 1}, {40, 30, 1}, {41, 40, 1}};
  std::vector<cv::DMatch> matches = {{0, 0, 1.0f}, {1, 1, 2.0f}, {2, 2, 3.0f}, {3, 3, 10.0f}};
};

std::vector<int> KeptQueries(const OutlierRuleResult& r) {
  std::vector<int> q;
  for (const cv::DMatch& m : r.kept) q.push_back(m.queryIdx);
  return q;
}

TEST(OutlierRuleTest, DescriptorReadingKeepsMatchesAtOrBelowTheMeanDescriptorDistance) {
  const HandMade h;
  const OutlierRuleResult r =
      ApplyOutlierRule(h.matches, h.left, h.right, {OutlierDistance::kDescriptor});
  EXPECT_DOUBLE_EQ(r.mu, 4.0);
  EXPECT_EQ(r.keep, (std::vector<uint8_t>{1, 1, 1, 0}));
  EXPECT_EQ(KeptQueries(r), (std::vector<int>{0, 1, 2}));
}

TEST(OutlierRuleTest, PixelReadingKeepsMatchesAtOrBelowTheMeanDisplacement) {
  const HandMade h;
  EXPECT_EQ(MatchDistances(h.matches, h.left, h.right, OutlierDistance::kPixel),
            (std::vector<double>{5, 0, 10, 1}));
  const OutlierRuleResult r =
      ApplyOutlierRule(h.matches, h.left, h.right, {OutlierDistance::kPixel});
  EXPECT_DOUBLE_EQ(r.mu, 4.0);
  EXPECT_EQ(r.keep, (std::vector<uint8_t>{0, 1, 0, 1}));
  EXPECT_EQ(KeptQueries(r), (std::vector<int>{1, 3}));
}

TEST(OutlierRuleTest, MatchExactlyAtTheMeanIsKept) {
  const std::vector<cv::DMatch> matches = {{0, 0, 2.0f}, {1, 1, 4.0f}, {2, 2, 6.0f}};
  const OutlierRuleResult r = ApplyOutlierRule(matches, {}, {}, {OutlierDistance::kDescriptor});
  EXPECT_DOUBLE_EQ(r.mu, 4.0);
  EXPECT_EQ(r.keep, (std::vector<uint8_t>{1, 1, 0}));
}

TEST(OutlierRuleTest, OffKeepsEverything) {
  const HandMade h;
  const OutlierRuleResult r = ApplyOutlierRule(h.matches, h.left, h.right, {OutlierDistance::kOff});
  EXPECT_EQ(r.keep, (std::vector<uint8_t>{1, 1, 1, 1}));
  EXPECT_EQ(r.kept.size(), 4u);
  EXPECT_EQ(r.mu, 0.0);
}

TEST(OutlierRuleTest, EmptyInputAndBadIndices) {
  const OutlierRuleResult r = ApplyOutlierRule({}, {}, {}, {OutlierDistance::kPixel});
  EXPECT_TRUE(r.keep.empty());
  EXPECT_TRUE(r.kept.empty());
  const HandMade h;
  std::vector<cv::DMatch> bad = h.matches;
  bad[2].trainIdx = 9;
  EXPECT_THROW(ApplyOutlierRule(bad, h.left, h.right, {OutlierDistance::kPixel}), InputError);
}

TEST(OutlierRuleOptionsTest, ReadsTheReadingByName) {
  OutlierRuleOptions o;
  ReadOptions(YAML::Load("{distance: pixel}"), "outlier", o);
  EXPECT_EQ(o.distance, OutlierDistance::kPixel);
  EXPECT_THROW(ReadOptions(YAML::Load("{distance: median}"), "outlier", o), InputError);
}

// Measurement for docs/features.md: which reading of the paper's rule keeps correct matches?
// Plain SIFT, ratio 0.8 + cross check, without and with CLAHE (default EnhanceOptions), then the
// rule under each reading. Prints a table; asserts invariants only.
TEST(OutlierRuleStudy, ReadingsOnMiddleburyAndFlsea) {
  std::vector<testing::StereoPair> pairs = testing::MiddleburyPairs();
  pairs.push_back(testing::FlseaPair());
  std::printf("| pair | CLAHE | SIFT L/R | reading | mu | kept | with GT | correct | share |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (const testing::StereoPair& p : pairs) {
    const cv::Mat gt = p.disparity.empty() ? cv::Mat() : testing::LoadDisparity(p);
    for (bool clahe : {false, true}) {
      const cv::Mat left = testing::LoadGrey(p.left, clahe);
      const cv::Mat right = testing::LoadGrey(p.right, clahe);
      ASSERT_FALSE(left.empty()) << p.left;
      ASSERT_FALSE(right.empty()) << p.right;
      const Features l = DetectFeatures(left, FeatureOptions{});
      const Features r = DetectFeatures(right, FeatureOptions{});
      const MatchResult m = MatchFeatures(l, r, MatchOptions{});
      ASSERT_FALSE(m.matches.empty()) << p.name;
      testing::Score off_score;
      for (OutlierDistance reading :
           {OutlierDistance::kOff, OutlierDistance::kDescriptor, OutlierDistance::kPixel}) {
        const OutlierRuleResult kept =
            ApplyOutlierRule(m.matches, l.keypoints, r.keypoints, {reading});
        const testing::Score s = testing::ScoreMatches(kept.kept, l, r, gt);
        if (gt.empty()) {
          std::printf("| %s | %s | %zu/%zu | %s | %.1f | %d | - | - | - |\n", p.name.c_str(),
                      clahe ? "yes" : "no", l.keypoints.size(), r.keypoints.size(),
                      EnumToString(reading).c_str(), kept.mu, s.matches);
        } else {
          std::printf("| %s | %s | %zu/%zu | %s | %.1f | %d | %d | %d | %.1f%% |\n", p.name.c_str(),
                      clahe ? "yes" : "no", l.keypoints.size(), r.keypoints.size(),
                      EnumToString(reading).c_str(), kept.mu, s.matches, s.known, s.correct,
                      100.0 * s.share());
        }
        if (reading == OutlierDistance::kOff) {
          off_score = s;
          EXPECT_EQ(s.matches, static_cast<int>(m.matches.size()));
        } else {
          // The mean rule removes something and keeps something (distances are not all equal).
          EXPECT_GT(s.matches, 0) << p.name;
          EXPECT_LT(s.matches, off_score.matches) << p.name;
          EXPECT_GT(kept.mu, 0.0) << p.name;
        }
        if (p.name == "venus" && !clahe) {
          // Cross-checked SIFT measured 94.6% here (docs/features.md): floors, not results.
          EXPECT_GE(s.matches, 100) << EnumToString(reading);
          EXPECT_GE(s.share(), reading == OutlierDistance::kDescriptor ? 0.95 : 0.9)
              << EnumToString(reading);
        }
      }
    }
  }
}

}  // namespace
}  // namespace reefmesh
