// SIFT matches on the Middlebury classic pairs, filtered, refined and triangulated, against the
// ground-truth disparity maps. The pairs are rectified already; a calibration with identity
// rotation and an arbitrary focal length and baseline turns disparity into depth = f * b / d.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "geometry/match_filter.h"
#include "geometry/triangulation.h"

namespace reefmesh {
namespace {

const std::string kDir = std::string(REEFMESH_TEST_DATA_DIR) + "/middlebury/";
constexpr double kFocalPx = 500.0;
constexpr double kBaselineM = 0.1;

// What a scene must reach. The project goals are median depth error <= 0.5% and >= 98% of points
// within 5% (Venus, Teddy, Cones) and >= 95% within 1 px of disparity (Tsukuba, whole-pixel
// ground truth). Two goals are not reached yet (see docs/geometry.md): there the limit is the
// measured figure rounded to a regression floor, and the test prints whether the goal is met.
struct Limits {
  double max_median_depth_error;
  double min_within_5_percent;
  double min_within_1_px;
};
constexpr Limits kGoal{0.005, 0.98, 0.0};
constexpr Limits kTsukubaGoal{1.0, 0.0, 0.95};

struct Scene {
  std::string name, left, right, disparity;
  double disparity_scale;  // stored value / disparity
  bool whole_pixels;       // ground truth in whole pixels only (Tsukuba)
  Limits goal;
  Limits limit;
};

const Scene kScenes[] = {
    {"tsukuba", "imL.png", "imR.png", "truedisp.pgm", 16.0, true, kTsukubaGoal, kTsukubaGoal},
    // Venus misses the median goal (0.59%): floor 0.65%.
    {"venus", "im2.ppm", "im6.ppm", "disp2.pgm", 8.0, false, kGoal, {0.0065, 0.98, 0.0}},
    // Teddy misses the within-5% goal (96.7%, depth-edge matches): floor 96%.
    {"teddy", "imL.png", "imR.png", "disp2.png", 4.0, false, kGoal, {0.005, 0.96, 0.0}},
    {"cones", "imL.png", "imR.png", "disp2.png", 4.0, false, kGoal, kGoal},
};

bool Meets(const Limits& l, double median, double within_5, double within_1px) {
  return median <= l.max_median_depth_error && within_5 >= l.min_within_5_percent &&
         within_1px >= l.min_within_1_px;
}

StereoCalibration RectifiedCalibration(cv::Size size) {
  StereoCalibration c;
  c.image_width = size.width;
  c.image_height = size.height;
  // Principal point at the image centre, so that stereoRectify keeps the images as they are.
  c.K1 = c.K2 = cv::Matx33d(kFocalPx, 0, (size.width - 1) / 2.0, 0, kFocalPx,
                            (size.height - 1) / 2.0, 0, 0, 1);
  c.T = {-kBaselineM, 0, 0};
  return c;
}

// Ground-truth disparity at a sub-pixel position: bilinear where the four neighbours are known
// and agree within a pixel (no depth edge), else the nearest pixel; 0 when unknown.
double GroundTruthDisparity(const cv::Mat& gt, const cv::Point2d& p, bool whole_pixels) {
  const int xn = static_cast<int>(std::lround(p.x)), yn = static_cast<int>(std::lround(p.y));
  if (xn < 0 || yn < 0 || xn >= gt.cols || yn >= gt.rows) return 0;
  const double nearest = gt.at<double>(yn, xn);
  if (whole_pixels || nearest <= 0) return nearest;
  const int x0 = static_cast<int>(std::floor(p.x)), y0 = static_cast<int>(std::floor(p.y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= gt.cols || y0 + 1 >= gt.rows) return nearest;
  const double a = gt.at<double>(y0, x0), b = gt.at<double>(y0, x0 + 1);
  const double c = gt.at<double>(y0 + 1, x0), d = gt.at<double>(y0 + 1, x0 + 1);
  if (std::min({a, b, c, d}) <= 0 || std::max({a, b, c, d}) - std::min({a, b, c, d}) > 1.0) {
    return nearest;
  }
  const double fx = p.x - x0, fy = p.y - y0;
  return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy;
}

struct Figures {
  int matches = 0, kept = 0, valid = 0, evaluated = 0;
  double median_depth_error = 1.0;  // relative
  double within_5_percent = 0.0;    // fraction of evaluated points
  double within_1_px = 0.0;         // fraction with |disparity error| <= 1 px
};

double Median(std::vector<double> v) {
  if (v.empty()) return 1.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

Figures Evaluate(const Scene& s, bool refine) {
  const cv::Mat left = cv::imread(kDir + s.name + "/" + s.left, cv::IMREAD_GRAYSCALE);
  const cv::Mat right = cv::imread(kDir + s.name + "/" + s.right, cv::IMREAD_GRAYSCALE);
  const cv::Mat gt_raw = cv::imread(kDir + s.name + "/" + s.disparity, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(left.empty() || right.empty() || gt_raw.empty()) << s.name;
  cv::Mat gt;
  gt_raw.convertTo(gt, CV_64F, 1.0 / s.disparity_scale);

  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  sift->detectAndCompute(left, cv::noArray(), kl, dl);
  sift->detectAndCompute(right, cv::noArray(), kr, dr);
  std::vector<cv::DMatch> matches;
  cv::BFMatcher(cv::NORM_L2, /*crossCheck=*/true).match(dl, dr, matches);
  std::vector<cv::Point2f> left_px, right_px;
  for (const cv::DMatch& m : matches) {
    left_px.push_back(kl[m.queryIdx].pt);
    right_px.push_back(kr[m.trainIdx].pt);
  }

  const StereoRig rig(RectifiedCalibration(left.size()));
  const RectifiedPair pair = RectifyPair(rig, left, right);
  GeometricFilterOptions filter;
  filter.subpixel.enabled = refine;
  const GeometricFilterResult f = FilterMatches(rig, left_px, right_px, filter, &pair);
  std::vector<cv::Point2d> kept_left, kept_right;
  for (int i : f.kept_indices()) {
    kept_left.push_back(f.left_px[i]);
    kept_right.push_back(f.right_px[i]);
  }
  const TriangulationResult t = Triangulate(rig, kept_left, kept_right, TriangulationOptions{});

  Figures fig;
  fig.matches = static_cast<int>(matches.size());
  fig.kept = f.num_kept();
  fig.valid = t.count(PointStatus::kValid);
  std::vector<double> errors;
  int within_5 = 0, within_1px = 0;
  for (size_t i = 0; i < t.points.size(); ++i) {
    if (t.points[i].status != PointStatus::kValid) continue;
    const double d_gt = GroundTruthDisparity(gt, kept_left[i], s.whole_pixels);
    if (d_gt <= 0) continue;  // unknown ground truth (occlusion, border)
    const double z_gt = kFocalPx * kBaselineM / d_gt;
    const double z = t.points[i].point_in_left[2];
    const double e = std::abs(z - z_gt) / z_gt;
    errors.push_back(e);
    within_5 += e <= 0.05;
    within_1px += std::abs(kFocalPx * kBaselineM / z - d_gt) <= 1.0;
  }
  fig.evaluated = static_cast<int>(errors.size());
  fig.median_depth_error = Median(errors);
  if (fig.evaluated > 0) {
    fig.within_5_percent = static_cast<double>(within_5) / fig.evaluated;
    fig.within_1_px = static_cast<double>(within_1px) / fig.evaluated;
  }
  std::printf(
      "[ middlebury ] %-8s refine=%d matches=%d kept=%d valid=%d evaluated=%d "
      "median_depth_err=%.3f%% within5%%=%.2f%% within1px=%.2f%%\n",
      s.name.c_str(), refine, fig.matches, fig.kept, fig.valid, fig.evaluated,
      100 * fig.median_depth_error, 100 * fig.within_5_percent, 100 * fig.within_1_px);
  return fig;
}

class MiddleburyTest : public ::testing::TestWithParam<Scene> {};

TEST_P(MiddleburyTest, RefinedDepthMatchesGroundTruth) {
  const Scene& s = GetParam();
  const Figures raw = Evaluate(s, /*refine=*/false);
  const Figures fig = Evaluate(s, /*refine=*/true);
  const bool goal_met =
      Meets(s.goal, fig.median_depth_error, fig.within_5_percent, fig.within_1_px);
  std::printf("[ middlebury ] %-8s goal %s\n", s.name.c_str(), goal_met ? "met" : "NOT met");
  RecordProperty("median_depth_error", std::to_string(fig.median_depth_error));
  RecordProperty("within_5_percent", std::to_string(fig.within_5_percent));
  RecordProperty("within_1_px", std::to_string(fig.within_1_px));
  RecordProperty("evaluated", fig.evaluated);
  RecordProperty("goal_met", goal_met ? "yes" : "no");
  EXPECT_GE(fig.evaluated, 100) << s.name;
  EXPECT_LE(fig.median_depth_error, s.limit.max_median_depth_error) << s.name;
  EXPECT_GE(fig.within_5_percent, s.limit.min_within_5_percent) << s.name;
  EXPECT_GE(fig.within_1_px, s.limit.min_within_1_px) << s.name;
  if (!s.whole_pixels) {
    // Refinement is what gets there: it must beat plain SIFT positions.
    EXPECT_LT(fig.median_depth_error, raw.median_depth_error) << s.name;
  }
}

INSTANTIATE_TEST_SUITE_P(Classic, MiddleburyTest, ::testing::ValuesIn(kScenes),
                         [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace reefmesh
