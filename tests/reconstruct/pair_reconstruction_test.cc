// The whole per-pair pipeline on real pairs with ground truth (Middlebury classic) and on the
// real underwater FLSea pair (no calibration).
#include "reconstruct/pair_reconstruction.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <functional>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "../features/stereo_eval.h"
#include "io/calibration.h"

namespace reefmesh {
namespace {

using testing::StereoPair;

// Any focal length and baseline make a metric rig for a rectified pair: depth = f * b / d.
constexpr double kFocalPx = 1000.0;
constexpr double kBaselineM = 0.1;

StereoCalibration RectifiedRig(const cv::Size& size) {
  StereoCalibration c;
  c.image_width = size.width;
  c.image_height = size.height;
  c.K1 = cv::Matx33d(kFocalPx, 0, (size.width - 1) / 2.0, 0, kFocalPx, (size.height - 1) / 2.0, 0,
                     0, 1);
  c.K2 = c.K1;
  c.D1 = c.D2 = {0, 0, 0, 0, 0};
  c.R = cv::Matx33d::eye();
  c.T = cv::Vec3d(-kBaselineM, 0, 0);
  return c;
}

struct DepthScore {
  int points = 0, compared = 0, within_1pct = 0, within_5pct = 0, within_1px = 0;
  double median_error = 0;  // relative depth error
};

DepthScore ScoreDepth(const PairResult& r, const cv::Mat& gt_disparity, bool whole_pixels) {
  DepthScore s;
  std::vector<double> errors;
  for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
    const TriangulatedPoint& p = r.triangulation.points[i];
    if (p.status != PointStatus::kValid) continue;
    ++s.points;
    const double gt_d = testing::GroundTruthDisparity(gt_disparity, r.left_px[i], whole_pixels);
    if (gt_d <= 0) continue;
    ++s.compared;
    const double gt_z = kFocalPx * kBaselineM / gt_d;
    const double err = std::abs(p.point_in_left[2] - gt_z) / gt_z;
    errors.push_back(err);
    if (err <= 0.01) ++s.within_1pct;
    if (err <= 0.05) ++s.within_5pct;
    const double d = kFocalPx * kBaselineM / p.point_in_left[2];
    if (std::abs(d - gt_d) <= 1.0) ++s.within_1px;
  }
  if (!errors.empty()) {
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    s.median_error = errors[errors.size() / 2];
  }
  return s;
}

DepthScore RunScene(const StereoPair& pair, const PairOptions& options) {
  const cv::Mat left = cv::imread(pair.left, cv::IMREAD_COLOR);
  const cv::Mat right = cv::imread(pair.right, cv::IMREAD_COLOR);
  const StereoCalibration calib = RectifiedRig(left.size());
  const PairResult r = ReconstructPair(left, right, &calib, options);
  return ScoreDepth(r, testing::LoadDisparity(pair), pair.name == "tsukuba");
}

class MiddleburyPairTest : public ::testing::TestWithParam<StereoPair> {};

TEST_P(MiddleburyPairTest, DefaultPipelineMatchesGroundTruthDepth) {
  const StereoPair& pair = GetParam();
  const DepthScore s = RunScene(pair, PairOptions{});
  const double share5 = s.compared ? static_cast<double>(s.within_5pct) / s.compared : 0;
  const double share1px = s.compared ? static_cast<double>(s.within_1px) / s.compared : 0;
  std::printf(
      "[ pair     ] %-8s points %d compared %d median depth error %.3f%% within 1%% %.1f%% "
      "within 5%% %.1f%% within 1 px %.1f%%\n",
      pair.name.c_str(), s.points, s.compared, 100 * s.median_error,
      100.0 * s.within_1pct / std::max(1, s.compared), 100 * share5, 100 * share1px);
  EXPECT_GE(s.points, 100);
  if (pair.name == "tsukuba") {
    EXPECT_GE(share1px, 0.95);  // whole-pixel ground truth only
  } else {
    EXPECT_LE(s.median_error, 0.005);
    EXPECT_GE(share5, 0.98);
  }
}

// Plane smoothing (docs/pair.md, session 25) averages noise on flat patches and leaves relief
// alone: on Venus (planes) it lowers the median error, on Teddy and Cones (curved, many edges) it
// must not raise it; it moves disparities only, so the points are the same.
TEST(PairReconstructionTest, PlaneSmoothingHelpsPlanesAndDoesNotHurtRelief) {
  PairOptions off;
  off.plane_smoothing.enabled = false;
  for (const StereoPair& pair : testing::MiddleburyPairs()) {
    if (pair.name == "tsukuba") continue;  // whole-pixel ground truth cannot tell
    const DepthScore with = RunScene(pair, PairOptions{});
    const DepthScore without = RunScene(pair, off);
    std::printf("[ smooth   ] %-6s median %.3f%% -> %.3f%%\n", pair.name.c_str(),
                100 * without.median_error, 100 * with.median_error);
    EXPECT_EQ(with.points, without.points) << pair.name;
    if (pair.name == "venus") {
      EXPECT_LT(with.median_error, without.median_error - 0.0001);
    } else {
      EXPECT_LE(with.median_error, without.median_error + 0.00002) << pair.name;
    }
  }
}

// A calibration a little off leaves the rectified rows misaligned: Cones with its right image
// moved down by 0.6 px. The sub-pixel stage works along rows, so without the vertical alignment
// it loses about half the points (docs/pair.md, session 16); with it the pair keeps nearly all of
// them at the goal's accuracy.
TEST(PairReconstructionTest, VerticalAlignmentRecoversAMisalignedPair) {
  StereoPair cones;
  for (const StereoPair& p : testing::MiddleburyPairs()) {
    if (p.name == "cones") cones = p;
  }
  ASSERT_FALSE(cones.name.empty());
  const cv::Mat left = cv::imread(cones.left, cv::IMREAD_COLOR);
  const cv::Mat right = cv::imread(cones.right, cv::IMREAD_COLOR);
  ASSERT_FALSE(left.empty() || right.empty());
  cv::Mat moved;
  const cv::Matx23d down(1, 0, 0, 0, 1, 0.6);
  cv::warpAffine(right, moved, down, right.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  const StereoCalibration calib = RectifiedRig(left.size());
  const cv::Mat gt = testing::LoadDisparity(cones);

  PairOptions off;
  off.rectification.vertical_alignment.enabled = false;
  const DepthScore aligned = ScoreDepth(ReconstructPair(left, right, &calib, off), gt, false);
  const PairResult r = ReconstructPair(left, moved, &calib, PairOptions{});
  const DepthScore corrected = ScoreDepth(r, gt, false);
  const DepthScore uncorrected = ScoreDepth(ReconstructPair(left, moved, &calib, off), gt, false);
  std::printf("[ align    ] cones points: aligned %d, moved 0.6 px %d corrected, %d not\n",
              aligned.points, corrected.points, uncorrected.points);
  ASSERT_EQ(r.vertical_alignment.status, VerticalAlignmentStatus::kApplied);
  EXPECT_NEAR(r.vertical_alignment.row_offset.Offset(left.cols / 2.0, left.rows / 2.0), 0.6, 0.1);
  EXPECT_GE(corrected.points, 0.9 * aligned.points);
  EXPECT_LT(uncorrected.points, 0.75 * aligned.points);
  EXPECT_GE(corrected.within_5pct, 0.98 * corrected.compared);
  EXPECT_LE(corrected.median_error, 0.005);
}

INSTANTIATE_TEST_SUITE_P(Classic, MiddleburyPairTest,
                         ::testing::ValuesIn(testing::MiddleburyPairs()),
                         [](const auto& info) { return info.param.name; });

// Points of a real rig's pair that fall on its chessboard: on the board's plane, or off it.
struct BoardPoints {
  int on_plane = 0;
  int off_plane = 0;  // more than 10 mm from it: a wrong match
};

BoardPoints ScoreBoard(const std::string& name, const StereoCalibration& calib,
                       const PairOptions& options) {
  const std::string dir = testing::DataDir() + "chessboard/";
  const cv::Mat left = cv::imread(dir + "left" + name + ".jpg", cv::IMREAD_GRAYSCALE);
  const cv::Mat right = cv::imread(dir + "right" + name + ".jpg", cv::IMREAD_GRAYSCALE);
  // The board's plane from its corners, triangulated with the calibration.
  std::vector<cv::Point2f> cl, cr;
  EXPECT_TRUE(cv::findChessboardCorners(left, {9, 6}, cl) &&
              cv::findChessboardCorners(right, {9, 6}, cr))
      << name;
  if (cl.size() != 54 || cr.size() != 54) return {};
  const cv::TermCriteria stop(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01);
  cv::cornerSubPix(left, cl, {11, 11}, {-1, -1}, stop);
  cv::cornerSubPix(right, cr, {11, 11}, {-1, -1}, stop);
  std::vector<cv::Point2f> nl, nr;
  cv::undistortPoints(cl, nl, calib.K1, calib.D1);
  cv::undistortPoints(cr, nr, calib.K2, calib.D2);
  cv::Matx34d p1 = cv::Matx34d::eye(), p2;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p2(r, c) = calib.R(r, c);
    p2(r, 3) = calib.T(r);
  }
  cv::Mat x4;
  cv::triangulatePoints(p1, p2, nl, nr, x4);
  cv::Mat corners3(54, 3, CV_64F);
  for (int i = 0; i < 54; ++i) {
    for (int k = 0; k < 3; ++k) corners3.at<double>(i, k) = x4.at<float>(k, i) / x4.at<float>(3, i);
  }
  const cv::PCA pca(corners3, cv::Mat(), cv::PCA::DATA_AS_ROW);
  const cv::Vec3d centre(pca.mean), normal(pca.eigenvectors.row(2));
  std::vector<cv::Point2f> hull;
  cv::convexHull(cl, hull);

  const PairResult r = ReconstructPair(left, right, &calib, options);
  BoardPoints b;
  for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
    const TriangulatedPoint& p = r.triangulation.points[i];
    if (p.status != PointStatus::kValid) continue;
    if (cv::pointPolygonTest(hull, cv::Point2f(r.left_px[i]), true) < 3) continue;
    const double off_m = std::abs((cv::Vec3d(p.point_in_left) - centre).dot(normal));
    (off_m > 0.01 ? b.off_plane : b.on_plane)++;
  }
  return b;
}

TEST(PairReconstructionTest, RealChessboardPairsKeepPropagatedPointsOnTheBoard) {
  // A chessboard is the worst case for propagation: a prediction one period off correlates as
  // well as the true one. The uniqueness check on semi-global predictions removes some of those;
  // wrong points grown from wrong seed planes across the board remain (docs/pair.md).
  const StereoCalibration calib =
      ReadStereoCalibration(testing::DataDir() + "chessboard/reefmesh_calib.yaml");
  PairOptions without_check;
  without_check.propagation.min_uniqueness_margin = -1;
  BoardPoints checked, unchecked;
  for (const char* name :
       {"01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"}) {
    const BoardPoints a = ScoreBoard(name, calib, PairOptions{});
    const BoardPoints b = ScoreBoard(name, calib, without_check);
    checked.on_plane += a.on_plane;
    checked.off_plane += a.off_plane;
    unchecked.on_plane += b.on_plane;
    unchecked.off_plane += b.off_plane;
  }
  std::printf("[ board    ] on the plane %d, off it %d (without the uniqueness check %d, %d)\n",
              checked.on_plane, checked.off_plane, unchecked.on_plane, unchecked.off_plane);
  // 144 on, 10 off when written (158 / 10 before the semi-global edge margin).
  EXPECT_GE(checked.on_plane, 130);
  EXPECT_LT(checked.off_plane, unchecked.off_plane);
  EXPECT_LE(checked.off_plane, 0.07 * (checked.on_plane + checked.off_plane));
}

TEST(PairReconstructionTest, UncalibratedFlseaKeepsMatchesThroughFundamentalRansac) {
  const StereoPair pair = testing::FlseaPair();
  const cv::Mat left = cv::imread(pair.left, cv::IMREAD_COLOR);
  const cv::Mat right = cv::imread(pair.right, cv::IMREAD_COLOR);
  // With SIFT's threshold fixed (the paper's setting) and with the default low-contrast retry.
  for (const bool retry : {false, true}) {
    std::map<EnhanceMethod, int> kept;
    for (EnhanceMethod method : {EnhanceMethod::kNone, EnhanceMethod::kClahe}) {
      PairOptions o;
      o.enhance.method = method;
      if (!retry) o.features.sift.min_keypoints_per_mpx = 0;
      const PairResult r = ReconstructPair(left, right, nullptr, o);
      std::printf(
          "[ flsea    ] retry %d enhance %-5s keypoints %zu/%zu matched %zu rule %zu "
          "F-RANSAC %d\n",
          retry, EnumToString(method).c_str(), r.left.keypoints.size(), r.right.keypoints.size(),
          r.matching.matches.size(), r.outlier_rule.kept.size(), r.filters.num_kept());
      EXPECT_TRUE(r.triangulation.points.empty());
      EXPECT_LE(r.filters.num_kept(), static_cast<int>(r.outlier_rule.kept.size()));
      kept[method] = r.filters.num_kept();
      if (method == EnhanceMethod::kClahe) {
        EXPECT_EQ(r.status, PairStatus::kUncalibrated);
      }
    }
    EXPECT_GE(kept[EnhanceMethod::kClahe], 30);
    if (!retry) {
      // On this hazy real pair CLAHE is what makes matching work at a fixed threshold...
      EXPECT_GT(kept[EnhanceMethod::kClahe], 2 * kept[EnhanceMethod::kNone]);
    } else {
      // ...and the retry rescues the raw images (300 keypoints at the fixed threshold).
      EXPECT_GE(kept[EnhanceMethod::kNone], 30);
    }
  }
}

TEST(PairReconstructionTest, SnowAutoRetriesOnlyPairsWithFewPointsAndKeepsTheBetterPass) {
  const StereoPair pair = testing::MiddleburyPairs()[0];
  const cv::Mat left = cv::imread(pair.left, cv::IMREAD_COLOR);
  const cv::Mat right = cv::imread(pair.right, cv::IMREAD_COLOR);
  const StereoCalibration calib = RectifiedRig(left.size());
  PairOptions o;
  ASSERT_EQ(o.enhance.snow.mode, SnowMode::kAuto);
  // A clear in-air pair keeps far more than 5 % of its keypoints: one pass, no snow removal.
  const PairResult clear = ReconstructPair(left, right, &calib, o);
  EXPECT_FALSE(clear.snow_retried);
  EXPECT_FALSE(clear.snow_removed);
  EXPECT_GT(clear.num_valid_points(),
            o.enhance.snow.auto_max_point_fraction * clear.left.keypoints.size());
  // Every pair falls under a fraction of 1: the second pass runs, the pass with more points is
  // kept, and the time of both is counted.
  o.enhance.snow.auto_max_point_fraction = 1.0;
  const PairResult retried = ReconstructPair(left, right, &calib, o);
  EXPECT_TRUE(retried.snow_retried);
  o.enhance.snow.mode = SnowMode::kOn;
  const PairResult on = ReconstructPair(left, right, &calib, o);
  EXPECT_TRUE(on.snow_removed);
  EXPECT_FALSE(on.snow_retried);
  const PairResult& better = on.num_valid_points() > clear.num_valid_points() ? on : clear;
  EXPECT_EQ(retried.snow_removed, better.snow_removed);
  EXPECT_EQ(retried.num_valid_points(), better.num_valid_points());
  // Without a calibration there are no points to judge by: no retry.
  o.enhance.snow.mode = SnowMode::kAuto;
  EXPECT_FALSE(ReconstructPair(left, right, nullptr, o).snow_retried);
}

TEST(PairReconstructionTest, SizeMismatchNamesBothSizes) {
  const cv::Mat left(100, 120, CV_8UC1, cv::Scalar(10)), right(100, 120, CV_8UC1, cv::Scalar(10));
  const StereoCalibration calib = RectifiedRig(cv::Size(640, 480));
  try {
    ReconstructPair(left, right, &calib, PairOptions{});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("120x100"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("640x480"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReconstructPair(left, cv::Mat(50, 50, CV_8UC1), nullptr, PairOptions{}), InputError);
}

TEST(PairReconstructionTest, FlatImagesGiveNoMatchesNotAnError) {
  const cv::Mat flat(200, 240, CV_8UC3, cv::Scalar(40, 80, 60));
  const StereoCalibration calib = RectifiedRig(flat.size());
  const PairResult r = ReconstructPair(flat, flat, &calib, PairOptions{});
  EXPECT_EQ(r.status, PairStatus::kNoMatches);
  EXPECT_EQ(r.num_valid_points(), 0);
}

TEST(PairOptionsTest, CheckPrefixesTheSection) {
  PairOptions o;
  o.features.sift.contrast_threshold = -1;
  EXPECT_EQ(o.Check().message().rfind("features.sift.contrast_threshold = -1", 0), 0u)
      << o.Check().message();
}

}  // namespace
}  // namespace reefmesh

namespace reefmesh {
namespace {

// The defaults are chosen by correct points (within 5% of ground-truth depth), not by matches:
// this prints the comparison of docs/pair.md and checks that no single change of a default
// stage gives more correct points over the Middlebury scenes with sub-pixel ground truth while
// keeping the accuracy goals of issue 3: >= 98% of points within 5% in every scene (with a
// margin), and a median error <= 0.5% in every scene where the defaults reach it (more points
// bought with a median over the goal are not better points).
TEST(PairDefaultsStudy, DefaultsGiveTheMostCorrectPoints) {
  struct Variant {
    std::string name;
    std::function<void(PairOptions&)> change;
  };
  const std::vector<Variant> variants = {
      {"default", [](PairOptions&) {}},
      {"enhance=none", [](PairOptions& o) { o.enhance.method = EnhanceMethod::kNone; }},
      {"enhance=he", [](PairOptions& o) { o.enhance.method = EnhanceMethod::kHistEq; }},
      {"outlier_rule=off", [](PairOptions& o) { o.outlier_rule.distance = OutlierDistance::kOff; }},
      {"outlier_rule=pixel",
       [](PairOptions& o) { o.outlier_rule.distance = OutlierDistance::kPixel; }},
      {"subpixel=off", [](PairOptions& o) { o.filters.subpixel.enabled = false; }},
      {"cross_check=off", [](PairOptions& o) { o.match.cross_check = false; }},
      {"epipolar_guided=off", [](PairOptions& o) { o.match.epipolar_guided = false; }},
      {"neighbours=off", [](PairOptions& o) { o.filters.use_neighbours = false; }},
      {"center_window_always_judges",
       [](PairOptions& o) { o.filters.subpixel.center_window_min_zncc = -1; }},
      {"subpixel_on_enhanced", [](PairOptions& o) { o.filters.subpixel.on_enhanced = true; }},
      {"sift_upsample=false", [](PairOptions& o) { o.features.sift.upsample = false; }},
      {"propagation=off", [](PairOptions& o) { o.propagation.enabled = false; }},
      {"propagation_on_originals", [](PairOptions& o) { o.propagation.on_enhanced = false; }},
      {"propagation_match_on_enhanced",
       [](PairOptions& o) { o.propagation.match_on_enhanced = true; }},
  };
  // Reported, not candidates: without the paper's rule the pipeline is no longer the paper's
  // method (issue 3 asks which of its two readings the default takes, not whether to drop it).
  // Without the cross check these scenes give about 2 % more correct points (and the hazy pairs
  // 3.7 %) since the vertical alignment, but `reefmesh run`'s map of the six map dives gets 4 %
  // worse (median vertex error 4.96 -> 5.15 mm, docs/pair.md session 16): the map decides.
  const std::set<std::string> not_candidates = {"outlier_rule=off", "cross_check=off"};
  constexpr double kGoalMargin = 0.0025;
  constexpr double kMedianGoal = 0.005;
  std::set<std::string> default_meets_median;  // scenes
  std::map<std::string, int> correct;
  std::map<std::string, bool> meets_goal;
  for (const Variant& v : variants) {
    meets_goal[v.name] = true;
    PairOptions o;
    v.change(o);
    std::string line;
    for (const StereoPair& pair : testing::MiddleburyPairs()) {
      if (pair.name == "tsukuba") continue;  // whole-pixel ground truth cannot judge 5% at depth
      const DepthScore s = RunScene(pair, o);
      correct[v.name] += s.within_5pct;
      // The goal with a margin: a scene's share moves by a quarter point between settings that
      // are equivalent elsewhere (docs/pair.md), and unseen pairs will differ more.
      if (s.within_5pct < (0.98 + kGoalMargin) * s.compared) meets_goal[v.name] = false;
      if (v.name == "default" && s.median_error <= kMedianGoal)
        default_meets_median.insert(pair.name);
      if (default_meets_median.count(pair.name) && s.median_error > kMedianGoal)
        meets_goal[v.name] = false;
      line += " " + pair.name + " " + std::to_string(s.within_5pct) + "/" +
              std::to_string(s.compared) + " (median " +
              std::to_string(100 * s.median_error).substr(0, 5) + "%)";
    }
    std::printf("[ defaults ] %-20s correct %4d%s:%s\n", v.name.c_str(), correct[v.name],
                meets_goal[v.name] ? "" : " (misses a goal)", line.c_str());
  }
  EXPECT_TRUE(meets_goal["default"]);
  // neighbours and subpixel.on_enhanced were chosen on other data (the hazy synthetic pairs and
  // the sample dive's map, docs/pair.md); on these scenes they may move a few edge points
  // (subpixel_on_enhanced: 1383 against 1375 since the 1/4 px SIFT keypoint correction).
  constexpr double kOtherDataTolerance = 0.01;
  for (const Variant& v : variants) {
    if (meets_goal[v.name] && !not_candidates.count(v.name)) {
      EXPECT_GE(correct["default"], (1 - kOtherDataTolerance) * correct[v.name]) << v.name;
    }
  }
}

}  // namespace
}  // namespace reefmesh
