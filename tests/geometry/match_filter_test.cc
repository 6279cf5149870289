#include "geometry/match_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "synthetic_rig.h"

namespace reefmesh {
namespace {

using testing::AddNoise;
using testing::InImage;
using testing::RandomScene;
using testing::SyntheticCalibration;

// The screening stages only: random scenes have no surface for the neighbour stage to check.
GeometricFilterOptions NoRefinement() {
  GeometricFilterOptions o;
  o.subpixel.enabled = false;
  o.use_neighbours = false;
  return o;
}

// Inliers followed by injected outliers, each built to fail one stage.
struct Injected {
  std::vector<cv::Point2d> left, right;
  std::vector<MatchStatus> expected;
};

Injected InliersAndOutliers(const StereoRig& rig, int inliers) {
  Injected m;
  auto scene = RandomScene(rig, inliers, 0.8, 8.0, 21);
  // Small enough noise that no inlier strays a pixel off its epipolar line.
  AddNoise(scene.left_px, 0.15, 22);
  AddNoise(scene.right_px, 0.15, 23);
  m.left = scene.left_px;
  m.right = scene.right_px;
  m.expected.assign(inliers, MatchStatus::kKept);
  auto add = [&](const cv::Vec3d& X, cv::Point2d right_shift, MatchStatus expected) {
    m.left.push_back(rig.ProjectLeft({X})[0]);
    m.right.push_back(rig.ProjectRight({X})[0] + right_shift);
    m.expected.push_back(expected);
  };
  for (int k = 0; k < 10; ++k) {
    const cv::Vec3d X(0.05 * k - 0.2, 0.03 * k - 0.1, 2.0 + 0.2 * k);
    add(X, {0, 6.0 + k}, MatchStatus::kEpipolar);  // off the epipolar line
    // On the epipolar line but right of the left point in the rectified pair.
    const cv::Point2d left_rect = rig.LeftToRectified({rig.ProjectLeft({X})[0]})[0];
    m.left.push_back(rig.ProjectLeft({X})[0]);
    m.right.push_back(rig.RectifiedToRight({left_rect + cv::Point2d(20.0 + k, 0)})[0]);
    m.expected.push_back(MatchStatus::kDisparityRange);
    add(cv::Vec3d(0.1 * k, -0.2, 40.0 + k), {0, 0}, MatchStatus::kDepthRange);     // beyond 30 m
    add(cv::Vec3d(0.01 * k - 0.05, 0.01, 0.3), {0, 0}, MatchStatus::kDepthRange);  // before 0.5 m
  }
  return m;
}

TEST(GeometricFilterTest, DropsInjectedOutliersAtTheirStageAndKeepsInliers) {
  const StereoRig rig(SyntheticCalibration());
  const Injected m = InliersAndOutliers(rig, 400);
  GeometricFilterOptions o = NoRefinement();
  o.max_disparity_px = 400;
  o.min_depth_m = 0.5;
  const GeometricFilterResult r = FilterMatches(rig, m.left, m.right, o);
  ASSERT_EQ(r.status.size(), m.expected.size());
  for (size_t i = 0; i < m.expected.size(); ++i) {
    EXPECT_EQ(r.status[i], m.expected[i]) << i << ": " << EnumToString(r.status[i]);
  }
  // Stage counts: input, then what each stage left.
  ASSERT_EQ(r.stages.size(), 6u);
  EXPECT_EQ(r.stages[0].name, "input");
  EXPECT_EQ(r.stages[0].remaining, 440);
  EXPECT_EQ(r.stages[1].name, "epipolar");
  EXPECT_EQ(r.stages[1].remaining, 430);
  EXPECT_EQ(r.stages[2].remaining, 420);
  EXPECT_EQ(r.stages[3].remaining, 420);  // positive depth: nothing left to drop
  EXPECT_EQ(r.stages[4].remaining, 400);
  EXPECT_EQ(r.stages[5].name, "reprojection");
  EXPECT_EQ(r.stages[5].remaining, 400);
  EXPECT_EQ(r.num_kept(), 400);
  EXPECT_EQ(r.kept_indices().size(), 400u);
}

TEST(GeometricFilterTest, NeighbourStageDropsDisparityJumpsOffASurface) {
  const StereoRig rig(SyntheticCalibration());
  // A tilted, gently curved seafloor 1.5-2.5 m below the rig, seen on a 30 px grid.
  std::vector<cv::Point2d> left, right;
  std::vector<bool> injected;
  for (int v = 40; v < 700; v += 30) {
    for (int u = 40; u < 1240; u += 30) {
      const double x = (u - 640.5) / 800.0, y = (v - 359.5) / 805.0;
      const double z = 2.0 + 0.4 * x + 0.1 * std::sin(3 * y);
      const cv::Vec3d X(x * z, y * z, z);
      const cv::Point2d l = rig.ProjectLeft({X})[0], r = rig.ProjectRight({X})[0];
      if (!InImage(l, rig.calibration(), 10) || !InImage(r, rig.calibration(), 10)) continue;
      left.push_back(l);
      right.push_back(r);
      injected.push_back(false);
    }
  }
  const int surface = static_cast<int>(left.size());
  ASSERT_GT(surface, 500);
  // Wrong matches on the epipolar line, 15-40 px off in disparity (a wrong look-alike), at
  // distinct places.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> jump(15.0, 40.0);
  for (int k = 0; k < 40; ++k) {
    const int i = (k * 37) % surface;
    const cv::Point2d l = left[i] + cv::Point2d(7, 11);
    const cv::Point2d l_rect = rig.LeftToRectified({l})[0];
    const cv::Point2d r_rect = rig.RightToRectified({right[i]})[0];
    const double true_disparity = rig.LeftToRectified({left[i]})[0].x - r_rect.x;
    left.push_back(l);
    right.push_back(rig.RectifiedToRight({{l_rect.x - true_disparity - jump(rng), l_rect.y}})[0]);
    injected.push_back(true);
  }
  GeometricFilterOptions o = NoRefinement();
  o.use_neighbours = true;
  const GeometricFilterResult r = FilterMatches(rig, left, right, o);
  ASSERT_EQ(r.stages.back().name, "neighbours");
  int dropped_injected = 0, dropped_surface = 0;
  for (size_t i = 0; i < left.size(); ++i) {
    if (r.status[i] == MatchStatus::kNeighbours)
      (injected[i] ? dropped_injected : dropped_surface)++;
    if (injected[i]) {
      EXPECT_NE(r.status[i], MatchStatus::kKept) << i;
    }
  }
  EXPECT_EQ(dropped_injected, 40);
  EXPECT_EQ(dropped_surface, 0);
  // Switched off, the stage neither runs nor drops.
  o.use_neighbours = false;
  const GeometricFilterResult off = FilterMatches(rig, left, right, o);
  EXPECT_NE(off.stages.back().name, "neighbours");
  EXPECT_EQ(off.num_kept(), static_cast<int>(left.size()));
}

TEST(GeometricFilterTest, PositiveDepthAndReprojectionStagesWorkAlone) {
  const StereoRig rig(SyntheticCalibration());
  auto scene = RandomScene(rig, 100, 0.8, 8.0, 31);
  std::vector<cv::Point2d> left = scene.left_px, right = scene.right_px;
  // Crossed rays (right point far right) put the point behind the cameras.
  left.push_back(rig.ProjectLeft({{0.1, 0.1, 3.0}})[0]);
  right.push_back(left.back() + cv::Point2d(200, 0));
  // Vertical disagreement that only the reprojection error sees with the epipolar stage off.
  left.push_back(rig.ProjectLeft({{-0.2, 0.1, 2.0}})[0]);
  right.push_back(rig.ProjectRight({{-0.2, 0.1, 2.0}})[0] + cv::Point2d(0, 9));
  GeometricFilterOptions o = NoRefinement();
  o.use_epipolar = false;
  o.use_disparity_range = false;
  const GeometricFilterResult r = FilterMatches(rig, left, right, o);
  EXPECT_EQ(r.status[100], MatchStatus::kNegativeDepth);
  EXPECT_EQ(r.status[101], MatchStatus::kReprojection);
  EXPECT_EQ(r.num_kept(), 100);
  ASSERT_EQ(r.stages.size(), 4u);  // input, positive depth, depth range, reprojection
}

TEST(GeometricFilterTest, RefinementNeedsTheRectifiedPair) {
  const StereoRig rig(SyntheticCalibration());
  EXPECT_THROW(FilterMatches(rig, std::vector<cv::Point2d>{}, {}, GeometricFilterOptions{}),
               InputError);
  EXPECT_THROW(FilterMatches(rig, std::vector<cv::Point2d>{{1, 1}}, {}, NoRefinement()),
               InputError);
  GeometricFilterOptions o = NoRefinement();
  o.max_depth_m = 0.01;
  EXPECT_NE(o.Check().message().find("max_depth_m = 0.01"), std::string::npos)
      << o.Check().message();
  o = NoRefinement();
  o.subpixel.min_zncc = 2;
  EXPECT_NE(o.Check().message().find("subpixel.min_zncc = 2"), std::string::npos);
}

TEST(FundamentalRansacTest, RejectsInjectedOutliersWithoutCalibration) {
  StereoCalibration c = SyntheticCalibration();
  c.D1.clear();  // a fundamental matrix models distortion-free cameras
  c.D2.clear();
  const StereoRig rig(c);
  auto scene = RandomScene(rig, 300, 0.8, 8.0, 41);
  AddNoise(scene.left_px, 0.2, 42);
  AddNoise(scene.right_px, 0.2, 43);
  std::vector<cv::Point2d> left = scene.left_px, right = scene.right_px;
  // True F = K2^-T [T]x R K1^-1, to tell which random outliers are really off their lines.
  const cv::Vec3d& t = c.T;
  const cv::Matx33d tx(0, -t[2], t[1], t[2], 0, -t[0], -t[1], t[0], 0);
  const cv::Matx33d F = c.K2.inv().t() * tx * c.R * c.K1.inv();
  std::mt19937 rng(44);
  std::uniform_real_distribution<double> ux(0, c.image_width - 1), uy(0, c.image_height - 1);
  std::vector<bool> clear_outlier;
  for (int k = 0; k < 60; ++k) {
    left.emplace_back(ux(rng), uy(rng));
    right.emplace_back(ux(rng), uy(rng));
    const cv::Vec3d line = F * cv::Vec3d(left.back().x, left.back().y, 1);
    const double dist = std::abs(line.dot(cv::Vec3d(right.back().x, right.back().y, 1))) /
                        std::hypot(line[0], line[1]);
    clear_outlier.push_back(dist > 3.0);
  }
  const GeometricFilterResult r = FilterMatchesUncalibrated(left, right, NoRefinement());
  int inliers_kept = 0, clear_outliers = 0, clear_outliers_dropped = 0;
  for (int i = 0; i < 300; ++i) inliers_kept += r.status[i] == MatchStatus::kKept;
  for (int k = 0; k < 60; ++k) {
    if (!clear_outlier[k]) continue;
    ++clear_outliers;
    clear_outliers_dropped += r.status[300 + k] == MatchStatus::kFundamental;
  }
  EXPECT_GE(clear_outliers, 50);
  EXPECT_EQ(clear_outliers_dropped, clear_outliers);
  EXPECT_GE(inliers_kept, 290);
  // The estimate matches the true F up to scale.
  const cv::Matx33d Fe = r.fundamental * (1.0 / cv::norm(r.fundamental));
  const cv::Matx33d Ft = F * (1.0 / cv::norm(F));
  EXPECT_LT(std::min(cv::norm(Fe - Ft), cv::norm(Fe + Ft)), 0.05);
  ASSERT_EQ(r.stages.size(), 2u);
  EXPECT_EQ(r.stages[1].name, "fundamental");
  EXPECT_EQ(r.stages[1].remaining, r.num_kept());
}

TEST(FundamentalRansacTest, TooFewMatchesDropsAllWithoutThrowing) {
  const std::vector<cv::Point2d> few = {{1, 2}, {3, 4}, {5, 6}};
  const GeometricFilterResult r = FilterMatchesUncalibrated(few, few, NoRefinement());
  EXPECT_EQ(r.num_kept(), 0);
  EXPECT_EQ(r.fundamental, cv::Matx33d::zeros());
}

}  // namespace
}  // namespace reefmesh
