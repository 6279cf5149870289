#include "geometry/vertical_alignment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "util/check.h"

namespace reefmesh {
namespace {

// Matches over a 1280x720 frame whose right rows are off by `truth` plus Gaussian noise of
// `noise_px` (times each match's scale when `scaled`), with a share of gross outliers.
struct Matches {
  std::vector<cv::Point2d> left, right;
  std::vector<double> scale;
};

Matches MakeMatches(const RowOffset& truth, int count, double noise_px, double outlier_share,
                    unsigned seed, cv::Rect2d region = {0, 0, 1280, 720}, bool scaled = true) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(region.x, region.x + region.width),
      uy(region.y, region.y + region.height), ud(5, 80), u01(0, 1), uout(-2.5, 2.5);
  std::normal_distribution<double> noise(0, 1);
  std::uniform_int_distribution<int> octave(0, 3);
  Matches m;
  for (int i = 0; i < count; ++i) {
    const double y = uy(rng), xr = ux(rng), d = ud(rng);
    const double scale = std::pow(2.0, octave(rng));  // coarser keypoints scatter more
    double dy = truth.Offset(xr, y) + noise_px * (scaled ? scale : 1.0) * noise(rng);
    if (u01(rng) < outlier_share) dy = uout(rng);
    m.left.emplace_back(xr + d, y);
    m.right.emplace_back(xr, y + dy);
    m.scale.push_back(scale);
  }
  return m;
}

TEST(VerticalAlignmentTest, RecoversAPlaneOffsetDespiteNoiseAndOutliers) {
  // A calibration a little off: 0.6 px at the origin, tilting by 0.5 px across the width.
  const RowOffset truth{0.6, 0.5 / 1280, -0.3 / 720};
  const Matches m = MakeMatches(truth, 500, 0.05, 0.1, 1);
  const VerticalAlignment a = EstimateVerticalAlignment(m.left, m.right, m.scale, {});
  ASSERT_EQ(a.status, VerticalAlignmentStatus::kApplied);
  EXPECT_EQ(a.candidates, 500);
  EXPECT_GT(a.inliers, 400);
  EXPECT_LT(a.inliers, 480);  // the gross outliers are left out
  for (const cv::Point2d p : {cv::Point2d(0, 0), cv::Point2d(1279, 0), cv::Point2d(0, 719),
                              cv::Point2d(1279, 719), cv::Point2d(640, 360)}) {
    EXPECT_NEAR(a.row_offset.Offset(p.x, p.y), truth.Offset(p.x, p.y), 0.03) << p;
  }
  // Weighting by scale: without it the coarse keypoints' scatter costs precision.
  const VerticalAlignment equal = EstimateVerticalAlignment(m.left, m.right, {}, {});
  ASSERT_EQ(equal.status, VerticalAlignmentStatus::kApplied);
  double weighted_error = 0, equal_error = 0;
  for (int y = 0; y < 720; y += 80) {
    for (int x = 0; x < 1280; x += 80) {
      weighted_error =
          std::max(weighted_error, std::abs(a.row_offset.Offset(x, y) - truth.Offset(x, y)));
      equal_error =
          std::max(equal_error, std::abs(equal.row_offset.Offset(x, y) - truth.Offset(x, y)));
    }
  }
  EXPECT_LT(weighted_error, equal_error);
}

TEST(VerticalAlignmentTest, AnAlignedPairIsLeftAlone) {
  const Matches m = MakeMatches({}, 500, 0.05, 0.1, 2);
  const VerticalAlignment a = EstimateVerticalAlignment(m.left, m.right, m.scale, {});
  EXPECT_EQ(a.status, VerticalAlignmentStatus::kBelowThreshold);
  EXPECT_LT(a.max_abs_offset_px, 0.05);
}

TEST(VerticalAlignmentTest, AnOffsetWithinTheRowsOwnScatterIsNotTrusted) {
  // 0.3 px, but the keypoint rows scatter 0.6 px about it: such a fit can be the keypoints' bias.
  const Matches m = MakeMatches({0.3, 0, 0}, 600, 0.6, 0.0, 3, {0, 0, 1280, 720}, false);
  const VerticalAlignment a = EstimateVerticalAlignment(m.left, m.right, {}, {});
  EXPECT_EQ(a.status, VerticalAlignmentStatus::kScattered);
  EXPECT_NEAR(a.residual_px, 0.6, 0.1);
  VerticalAlignmentOptions trusting;
  trusting.min_offset_to_scatter = 0;
  EXPECT_EQ(EstimateVerticalAlignment(m.left, m.right, {}, trusting).status,
            VerticalAlignmentStatus::kApplied);
}

TEST(VerticalAlignmentTest, ClusteredMatchesGiveAConstantOffset) {
  // All matches within a 30 px wide column: no slope along x can be told from them.
  const Matches m = MakeMatches({0.5, 0.001, 0}, 200, 0.02, 0.0, 4, {600, 0, 30, 720});
  const VerticalAlignment a = EstimateVerticalAlignment(m.left, m.right, m.scale, {});
  ASSERT_EQ(a.status, VerticalAlignmentStatus::kApplied);
  EXPECT_EQ(a.row_offset.per_x, 0.0);
  EXPECT_NE(a.row_offset.per_y, 0.0);
}

TEST(VerticalAlignmentTest, TooFewMatchesAndBadInput) {
  const Matches m = MakeMatches({1.0, 0, 0}, 20, 0.02, 0.0, 5);
  EXPECT_EQ(EstimateVerticalAlignment(m.left, m.right, m.scale, {}).status,
            VerticalAlignmentStatus::kTooFewMatches);
  // Matches farther from their row than max_offset_px do not count.
  const Matches far = MakeMatches({5.0, 0, 0}, 100, 0.02, 0.0, 6);
  const VerticalAlignment a = EstimateVerticalAlignment(far.left, far.right, far.scale, {});
  EXPECT_EQ(a.candidates, 0);
  EXPECT_EQ(a.status, VerticalAlignmentStatus::kTooFewMatches);
  EXPECT_THROW(EstimateVerticalAlignment(m.left, {}, {}, {}), InputError);
  EXPECT_THROW(EstimateVerticalAlignment(m.left, m.right, {1.0}, {}), InputError);
  VerticalAlignmentOptions bad;
  bad.min_matches = 1;
  EXPECT_THROW(EstimateVerticalAlignment(m.left, m.right, m.scale, bad), InputError);
  EXPECT_NE(bad.Check().message().find("min_matches"), std::string::npos);
}

TEST(VerticalAlignmentTest, AlignedRightPointsShareTheLeftRows) {
  const RowOffset truth{0.8, 0.0004, -0.0006};
  const Matches m = MakeMatches(truth, 50, 0.0, 0.0, 7);
  const std::vector<cv::Point2d> moved = AlignRightRectified(truth, m.right);
  ASSERT_EQ(moved.size(), m.right.size());
  for (size_t i = 0; i < moved.size(); ++i) {
    EXPECT_EQ(moved[i].x, m.right[i].x);
    EXPECT_NEAR(moved[i].y, m.left[i].y, 1e-6);
  }
}

}  // namespace
}  // namespace reefmesh
