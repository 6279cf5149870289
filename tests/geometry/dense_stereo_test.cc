#include "geometry/dense_stereo.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "util/status.h"

namespace reefmesh {
namespace {

constexpr double kFocalPx = 500.0;
constexpr double kBaselineM = 0.1;
constexpr double kDepthM = 1.9;  // disparity f B / Z = 26.32 px: not a whole pixel

// An ideal rectified rig: same intrinsics, no distortion, right camera 10 cm to the right
// (X_right = X_left + T with T = (-B, 0, 0)).
StereoCalibration IdealCalibration() {
  StereoCalibration c;
  c.image_width = 640;
  c.image_height = 480;
  c.K1 = cv::Matx33d(kFocalPx, 0, 319.5, 0, kFocalPx, 239.5, 0, 0, 1);
  c.K2 = c.K1;
  c.D1 = {0, 0, 0, 0, 0};
  c.D2 = c.D1;
  c.R = cv::Matx33d::eye();
  c.T = cv::Vec3d(-kBaselineM, 0, 0);
  return c;
}

// A band-limited random texture: a fronto-parallel plane at kDepthM seen by the left camera.
cv::Mat Texture() {
  cv::Mat noise(480, 640, CV_8U);
  cv::RNG rng(42);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat texture;
  cv::GaussianBlur(noise, texture, cv::Size(0, 0), 1.5);
  cv::normalize(texture, texture, 0, 255, cv::NORM_MINMAX);
  return texture;
}

// The same plane in the right camera: right(u, v) = left(u + d, v).
cv::Mat ShiftedLeft(const cv::Mat& left, double disparity_px) {
  const cv::Matx23d m(1, 0, disparity_px, 0, 1, 0);
  cv::Mat right;
  cv::warpAffine(left, right, m, left.size(), cv::INTER_CUBIC | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REFLECT);
  return right;
}

// Left colour image whose colour encodes the pixel, to check where colours come from.
cv::Mat PixelColours() {
  cv::Mat bgr(480, 640, CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(x % 256, y % 256, 77);
  return bgr;
}

class DenseStereoTest : public ::testing::Test {
 protected:
  DenseStereoTest() : rig_(IdealCalibration()) {
    left_ = Texture();
    right_ = ShiftedLeft(left_, kFocalPx * kBaselineM / kDepthM);
  }
  StereoRig rig_;
  cv::Mat left_, right_;
};

TEST_F(DenseStereoTest, FrontoParallelPlaneComesBackAtItsDepth) {
  const DenseStereo dense(rig_, {});
  const cv::Mat colours = PixelColours();
  const DensePoints out = dense.Compute(left_, right_, colours);
  ASSERT_EQ(out.points_in_left.size(), out.colors.size());
  ASSERT_EQ(out.points_in_left.size(), out.left_px.size());
  // At least 320 x 240 matched pixels sampled every 2nd pixel (19200), less the left band whose
  // partners are outside the right image (d = 26 of 640 columns).
  EXPECT_GT(out.points_in_left.size(), 17000u);
  std::vector<double> rel;
  for (size_t i = 0; i < out.points_in_left.size(); ++i) {
    const cv::Vec3f& p = out.points_in_left[i];
    rel.push_back(std::abs(p[2] - kDepthM) / kDepthM);
    // Colours come from the original left image at the point's pixel.
    const int x = static_cast<int>(std::lround(out.left_px[i].x));
    const int y = static_cast<int>(std::lround(out.left_px[i].y));
    ASSERT_EQ(out.colors[i], colours.at<cv::Vec3b>(y, x));
  }
  std::sort(rel.begin(), rel.end());
  const double median = rel[rel.size() / 2], p90 = rel[rel.size() * 9 / 10];
  EXPECT_LT(median, 0.01);
  EXPECT_LT(p90, 0.02);
  std::cout << "dense points " << out.points_in_left.size() << ", |z - Z| / Z median " << median
            << ", p90 " << p90 << "\n";
}

// A right image 2 px below the left rows (a calibration a little off): SGBM matches along rows
// and loses the fine texture; given the pair's row offset, it matches as on the aligned pair.
TEST_F(DenseStereoTest, TheRowOffsetPutsAMisalignedRightImageBackOnTheRows) {
  const cv::Matx23d down(1, 0, 0, 0, 1, 2.0);
  cv::Mat moved;
  cv::warpAffine(right_, moved, down, right_.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  const DenseStereo dense(rig_, {});
  const auto within_1_percent = [](const DensePoints& d) {
    size_t n = 0;
    for (const cv::Vec3f& p : d.points_in_left) n += std::abs(p[2] - kDepthM) <= 0.01 * kDepthM;
    return n;
  };
  const size_t aligned = within_1_percent(dense.Compute(left_, right_, left_));
  const size_t uncorrected = within_1_percent(dense.Compute(left_, moved, left_));
  const size_t corrected = within_1_percent(dense.Compute(left_, moved, left_, {}, {2.0, 0, 0}));
  std::cout << "dense points within 1 %: aligned " << aligned << ", moved 2 px " << uncorrected
            << ", corrected " << corrected << "\n";
  EXPECT_GT(corrected, 0.95 * aligned);
  EXPECT_LT(uncorrected, 0.5 * aligned);
}

// The left columns whose true partner lies left of the right image: SGBM finds some other,
// farther partner there, so the strip must give no points (nor any far outliers).
TEST_F(DenseStereoTest, TheStripTheRightCameraCannotSeeGivesNoPoints) {
  const double disparity_px = kFocalPx * kBaselineM / kDepthM;
  const DenseStereo dense(rig_, {});
  const DensePoints out = dense.Compute(left_, right_, left_);
  ASSERT_GT(out.points_in_left.size(), 15000u);
  int in_strip = 0;
  double worst = 0;
  for (size_t i = 0; i < out.points_in_left.size(); ++i) {
    if (out.left_px[i].x < disparity_px) ++in_strip;
    worst = std::max(worst, std::abs(out.points_in_left[i][2] - kDepthM) / kDepthM);
  }
  EXPECT_EQ(in_strip, 0);
  EXPECT_LT(worst, 0.1);
  std::cout << "strip test: " << out.points_in_left.size() << " points, worst |z - Z| / Z " << worst
            << "\n";
}

TEST_F(DenseStereoTest, PointsAtLeftPixelsGiveTheDepthThere) {
  const DenseStereo dense(rig_, {});
  const DensePoints out = dense.Compute(left_, right_, left_);
  const std::vector<cv::Point2f> px{{320, 240}, {400.3f, 100.7f}, {550, 420},
                                    {150, 300}, {-20, 240},       {320, 600}};
  const std::vector<cv::Vec3f> p = dense.PointsAtLeftPixels(out, px);
  ASSERT_EQ(p.size(), px.size());
  for (size_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(std::isfinite(p[i][2])) << px[i];
    EXPECT_NEAR(p[i][2], kDepthM, 0.01 * kDepthM) << px[i];
    // The keypoint's own ray, not the disparity pixel's centre.
    EXPECT_NEAR(kFocalPx * p[i][0] / p[i][2] + 319.5, px[i].x, 1e-3) << px[i];
    EXPECT_NEAR(kFocalPx * p[i][1] / p[i][2] + 239.5, px[i].y, 1e-3) << px[i];
  }
  // Outside the image: no depth.
  for (size_t i = 4; i < px.size(); ++i) EXPECT_TRUE(std::isnan(p[i][2])) << px[i];
  EXPECT_TRUE(std::isnan(dense.PointsAtLeftPixels(DensePoints{}, px)[0][2]));
}

// A patch that SGBM matches coherently at another disparity (as noise and snow give in turbid
// water): the pair's stereo points on the plane do not support it, so it gives no points, and the
// plane keeps its points.
TEST_F(DenseStereoTest, DisparitiesThePairsPointsDoNotSupportAreDropped) {
  cv::Mat right = right_.clone();
  const cv::Rect patch(300, 180, 120, 120);
  ShiftedLeft(left_, 12.0)(patch).copyTo(right(patch));  // depth 4.17 m there
  std::vector<cv::Vec3d> plane_points;  // the pair's stereo points: a 40 px grid on the plane
  for (double v = 20; v < 480; v += 40) {
    for (double u = 40; u < 640; u += 40) {
      plane_points.emplace_back((u - 319.5) * kDepthM / kFocalPx, (v - 239.5) * kDepthM / kFocalPx,
                                kDepthM);
    }
  }
  DenseStereoOptions off;
  off.max_points_disagreement_px = 0;
  const auto count = [&](const DensePoints& d, bool far) {
    size_t n = 0;
    for (const cv::Vec3f& p : d.points_in_left) {
      n += far ? p[2] > 1.5 * kDepthM : std::abs(p[2] - kDepthM) <= 0.01 * kDepthM;
    }
    return n;
  };
  const DensePoints unchecked = DenseStereo(rig_, off).Compute(left_, right, left_, plane_points);
  const DensePoints checked = DenseStereo(rig_, {}).Compute(left_, right, left_, plane_points);
  const DensePoints no_points = DenseStereo(rig_, {}).Compute(left_, right, left_);
  std::cout << "far points: unchecked " << count(unchecked, true) << ", checked "
            << count(checked, true) << "; on the plane " << count(unchecked, false) << " / "
            << count(checked, false) << "\n";
  EXPECT_GT(count(unchecked, true), 1000u);
  EXPECT_EQ(count(checked, true), 0u);
  EXPECT_GE(count(checked, false), 0.98 * static_cast<double>(count(unchecked, false)));
  // Without stereo points there is nothing to check against.
  EXPECT_EQ(no_points.points_in_left.size(), unchecked.points_in_left.size());
}

TEST(NearestPointsMedianGridTest, EachCellGetsTheMedianOfItsNearestPoints) {
  // Four points near the left edge with a stray value, four near the right edge.
  const std::vector<cv::Point2f> px{{2, 2},  {6, 2},  {2, 6},  {6, 6},
                                    {34, 2}, {38, 2}, {34, 6}, {38, 6}};
  const std::vector<float> values{10, 11, 12, 90, 50, 51, 52, 53};
  const cv::Mat grid = NearestPointsMedianGrid(px, values, cv::Size(40, 10), 8, 3);
  ASSERT_EQ(grid.size(), cv::Size(5, 2));
  // Cell (0, 0), centre (4, 4): all four left points are equally near; any three of them hold at
  // most one 90, so the median is 11 or 12.
  EXPECT_GE(grid.at<float>(0, 0), 11);
  EXPECT_LE(grid.at<float>(0, 0), 12);
  EXPECT_NEAR(grid.at<float>(0, 4), 51.5, 1.0);  // centre (36, 4): right points
  EXPECT_NEAR(grid.at<float>(1, 4), 51.5, 1.0);
  // Even count: the mean of the middle two of the four nearest.
  const cv::Mat even = NearestPointsMedianGrid(px, values, cv::Size(40, 10), 8, 4);
  EXPECT_FLOAT_EQ(even.at<float>(0, 0), 11.5f);
  // Fewer points than asked for: no grid.
  EXPECT_TRUE(NearestPointsMedianGrid(px, values, cv::Size(40, 10), 8, 9).empty());
}

// The ring search of the buckets gives the same medians as comparing every point, for sparse and
// dense point sets, points off the grid included.
TEST(NearestPointsMedianGridTest, MatchesTheMedianOverAllPoints) {
  cv::RNG rng(7);
  for (const int n : {5, 40, 3000}) {
    std::vector<cv::Point2f> px;
    std::vector<float> values;
    for (int i = 0; i < n; ++i) {
      px.emplace_back(rng.uniform(-20.f, 340.f), rng.uniform(-20.f, 200.f));
      values.push_back(rng.uniform(0.f, 100.f));
    }
    const int count = 5, cell = 8;
    const cv::Mat grid = NearestPointsMedianGrid(px, values, cv::Size(320, 180), cell, count);
    ASSERT_EQ(grid.size(), cv::Size(40, 23));
    for (int r = 0; r < grid.rows; ++r) {
      for (int c = 0; c < grid.cols; ++c) {
        const float x = (c + 0.5f) * cell, y = (r + 0.5f) * cell;
        std::vector<std::pair<float, float>> all;
        for (int i = 0; i < n; ++i) {
          all.emplace_back((px[i].x - x) * (px[i].x - x) + (px[i].y - y) * (px[i].y - y),
                           values[i]);
        }
        std::sort(all.begin(), all.end());
        std::vector<float> nearest;
        for (int i = 0; i < count; ++i) nearest.push_back(all[i].second);
        std::sort(nearest.begin(), nearest.end());
        ASSERT_FLOAT_EQ(grid.at<float>(r, c), nearest[count / 2])
            << n << " points, cell " << r << ", " << c;
      }
    }
  }
}

TEST_F(DenseStereoTest, BadOptionsNameTheKey) {
  auto message = [&](const DenseStereoOptions& o) -> std::string {
    try {
      DenseStereo dense(rig_, o);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  DenseStereoOptions o;
  o.block_size = 4;
  EXPECT_NE(message(o).find("dense.block_size"), std::string::npos) << message(o);
  o = {};
  o.max_depth_m = 0.5;  // below min_depth_m = 0.7
  EXPECT_NE(message(o).find("dense.max_depth_m"), std::string::npos) << message(o);
  o = {};
  o.sample_stride_px = 0;
  EXPECT_NE(message(o).find("dense.sample_stride_px"), std::string::npos) << message(o);
  o = {};
  o.points_support_count = 0;
  EXPECT_NE(message(o).find("dense.points_support_count"), std::string::npos) << message(o);
  EXPECT_EQ(message(DenseStereoOptions{}), "");
  const DenseStereo dense(rig_, {});
  EXPECT_THROW(dense.Compute(left_(cv::Rect(0, 0, 320, 240)), right_, left_), InputError);
}

}  // namespace
}  // namespace reefmesh
