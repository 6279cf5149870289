#include "geometry/subpixel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "synthetic_rig.h"

namespace reefmesh {
namespace {

using testing::SinusoidTexture;

// Fine texture (periods down to 3.3 px, still below the Nyquist limit) where interpolation
// matters: a window sampled between pixels is smoothed the more the nearer the half pixel.
double FineTexture(double x, double y) {
  return 128 + 35 * std::sin(1.9 * x + 0.3 * y) + 30 * std::sin(1.3 * x - 0.9 * y + 1.0) +
         25 * std::sin(0.7 * x + 1.7 * y + 2.0);
}

// Rectified pair of a fronto-parallel textured plane at disparity d: right(x) = left(x + d).
RectifiedPair ShiftedPair(double disparity_px, cv::Size size = {200, 120},
                          double (*texture)(double, double) = SinusoidTexture) {
  RectifiedPair p;
  p.left = cv::Mat(size, CV_32F);
  p.right = cv::Mat(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      p.left.at<float>(y, x) = static_cast<float>(texture(x, y));
      p.right.at<float>(y, x) = static_cast<float>(texture(x + disparity_px, y));
    }
  }
  p.ComputeSplineCoefficients();
  return p;
}

// A 200x120 rig whose rectification is the identity: same intrinsics, no distortion, the right
// camera 10 cm to the right.
StereoCalibration IdealCalibration() {
  StereoCalibration c;
  c.image_width = 200;
  c.image_height = 120;
  c.K1 = c.K2 = cv::Matx33d(300, 0, 99.5, 0, 300, 59.5, 0, 0, 1);
  c.T = {-0.1, 0, 0};
  return c;
}

TEST(SubpixelTest, RecoversSubpixelDisparityFromAWrongStart) {
  const double d_true = 17.37;
  const RectifiedPair pair = ShiftedPair(d_true);
  for (const auto method : {SubpixelMethod::kZnccParabola, SubpixelMethod::kLucasKanade}) {
    SubpixelOptions o;
    o.method = method;
    // Lucas-Kanade is limited by the bicubic interpolation of this texture (~0.01 px).
    const double tolerance = method == SubpixelMethod::kLucasKanade ? 0.02 : 0.15;
    for (const double start_error : {-1.4, -0.6, 0.3, 1.2}) {
      for (const cv::Point2d left : {cv::Point2d(100.3, 60.7), cv::Point2d(60, 40.2)}) {
        const SubpixelMatch m = RefineDisparity(pair, left, d_true + start_error, o);
        ASSERT_EQ(m.status, SubpixelStatus::kRefined) << EnumToString(method);
        EXPECT_NEAR(m.disparity_px, d_true, tolerance)
            << EnumToString(method) << " start " << start_error;
        EXPECT_GT(m.zncc, 0.99);
      }
    }
  }
}

TEST(SubpixelTest, ShearedWindowMatchesAFloorSeenObliquely) {
  // Disparity d(x, y) = a + gy y: a floor whose disparity grows by 0.35 px per row (the real
  // FLSea pair's is 0.38), so it changes by 3.5 px over an 11-pixel window.
  const double a = 4.0, gy = 0.35;
  const cv::Size size(200, 120);
  RectifiedPair pair;
  pair.left = cv::Mat(size, CV_32F);
  pair.right = cv::Mat(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      pair.left.at<float>(y, x) = static_cast<float>(SinusoidTexture(x, y));
      pair.right.at<float>(y, x) = static_cast<float>(SinusoidTexture(x + a + gy * y, y));
    }
  }
  pair.ComputeSplineCoefficients();
  SubpixelOptions o;
  o.min_zncc = 0.95;
  int unsheared_refined = 0;
  for (const cv::Point2d left : {cv::Point2d(100.3, 60.7), cv::Point2d(60, 40.2),
                                 cv::Point2d(140.5, 80), cv::Point2d(80.25, 70.5)}) {
    const double d_true = a + gy * left.y;
    const SubpixelMatch m = RefineDisparity(pair, left, d_true + 0.6, o, {0.0, gy});
    ASSERT_EQ(m.status, SubpixelStatus::kRefined) << left;
    EXPECT_NEAR(m.disparity_px, d_true, 0.02) << left;
    EXPECT_GT(m.zncc, 0.99);
    // The same window unsheared: the rows disagree by up to 1.75 px either way.
    const SubpixelMatch flat = RefineDisparity(pair, left, d_true + 0.6, o);
    unsheared_refined += flat.status == SubpixelStatus::kRefined;
  }
  EXPECT_EQ(unsheared_refined, 0);
  EXPECT_THROW(RefineDisparity(pair, {100, 60}, 20, o, {NAN, 0.0}), InputError);
}

TEST(SubpixelTest, BSplineSamplingBiasesTheDisparityLessThanCubicConvolution) {
  // Worst mean error over the sub-pixel fractions of the disparity, at whole-pixel left points
  // (propagation's corners), per interpolation.
  std::map<SubpixelInterpolation, double> worst_bias_px;
  for (const auto kernel :
       {SubpixelInterpolation::kCubicConvolution, SubpixelInterpolation::kCubicBSpline}) {
    SubpixelOptions o;
    o.interpolation = kernel;
    for (int eighth = 0; eighth < 8; ++eighth) {
      const double d_true = 12 + eighth / 8.0;
      const RectifiedPair pair = ShiftedPair(d_true, {200, 120}, FineTexture);
      double sum = 0;
      int n = 0;
      for (int y = 30; y <= 90; y += 10) {
        for (int x = 60; x <= 160; x += 10) {
          const SubpixelMatch m = RefineDisparity(pair, cv::Point2d(x, y), d_true + 0.3, o);
          ASSERT_EQ(m.status, SubpixelStatus::kRefined) << EnumToString(kernel) << " " << x;
          sum += m.disparity_px - d_true;
          ++n;
        }
      }
      worst_bias_px[kernel] = std::max(worst_bias_px[kernel], std::abs(sum / n));
    }
  }
  std::printf("[ bias     ] cubic convolution %.4f px, cubic B-spline %.4f px\n",
              worst_bias_px[SubpixelInterpolation::kCubicConvolution],
              worst_bias_px[SubpixelInterpolation::kCubicBSpline]);
  EXPECT_LT(worst_bias_px[SubpixelInterpolation::kCubicBSpline],
            0.25 * worst_bias_px[SubpixelInterpolation::kCubicConvolution]);
  EXPECT_LT(worst_bias_px[SubpixelInterpolation::kCubicBSpline], 0.02);
}

TEST(SubpixelTest, BSplineNeedsTheCoefficients) {
  RectifiedPair pair = ShiftedPair(10.0);
  pair.left_spline.release();
  EXPECT_THROW(RefineDisparity(pair, {100, 60}, 10, SubpixelOptions{}), InputError);
  SubpixelOptions o;
  o.interpolation = SubpixelInterpolation::kCubicConvolution;
  EXPECT_EQ(RefineDisparity(pair, {100, 60}, 10, o).status, SubpixelStatus::kRefined);
}

TEST(SubpixelTest, ToleratesGainAndOffsetBetweenViews) {
  RectifiedPair pair = ShiftedPair(9.6);
  pair.right = pair.right * 0.7 + 25.0;
  pair.ComputeSplineCoefficients();
  const SubpixelMatch m = RefineDisparity(pair, {120.5, 50.5}, 10.3, SubpixelOptions{});
  ASSERT_EQ(m.status, SubpixelStatus::kRefined);
  EXPECT_NEAR(m.disparity_px, 9.6, 0.02);
}

TEST(SubpixelTest, ReportsFailures) {
  const RectifiedPair pair = ShiftedPair(10.0);
  const SubpixelOptions o;
  EXPECT_EQ(RefineDisparity(pair, {3, 60}, 10, o).status, SubpixelStatus::kOutOfImage);
  EXPECT_EQ(RefineDisparity(pair, {100, 60}, 99, o).status, SubpixelStatus::kOutOfImage);
  EXPECT_EQ(RefineDisparity(pair, {100, 60}, 13.0, o).status, SubpixelStatus::kPeakAtBorder);

  RectifiedPair flat;
  flat.left = cv::Mat(120, 200, CV_32F, cv::Scalar(90));
  flat.right = cv::Mat(120, 200, CV_32F, 90.0);
  flat.ComputeSplineCoefficients();
  EXPECT_EQ(RefineDisparity(flat, {100, 60}, 10, o).status, SubpixelStatus::kLowTexture);

  // Right view of an unrelated texture: whatever the peak, the correlation is poor.
  RectifiedPair unrelated = ShiftedPair(10.0);
  cv::randu(unrelated.right, 0, 255);
  unrelated.ComputeSplineCoefficients();
  const SubpixelStatus s = RefineDisparity(unrelated, {100, 60}, 10, o).status;
  EXPECT_TRUE(s == SubpixelStatus::kLowCorrelation || s == SubpixelStatus::kPeakAtBorder ||
              s == SubpixelStatus::kDiverged)
      << EnumToString(s);
}

// Left columns below `edge` show a plane at disparity d_near, the rest one at d_far.
RectifiedPair DepthEdgePair(double d_near, double d_far, int edge, cv::Size size = {200, 120}) {
  RectifiedPair p;
  p.left = cv::Mat(size, CV_32F);
  p.right = cv::Mat(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      p.left.at<float>(y, x) = static_cast<float>(SinusoidTexture(x, y));
      // Right pixel x shows the left pixel x + d of whichever surface lands there.
      const double xl_near = x + d_near, xl_far = x + d_far;
      const double xl = xl_far >= edge ? xl_far : xl_near;
      p.right.at<float>(y, x) = static_cast<float>(SinusoidTexture(xl, y));
    }
  }
  p.ComputeSplineCoefficients();
  return p;
}

TEST(SubpixelTest, SmallWindowJudgesOnlyWhereItCorrelates) {
  const RectifiedPair pair = DepthEdgePair(12.0, 10.5, 100);
  SubpixelOptions always;
  always.center_window_min_zncc = -1;
  // Find left points next to the edge that the depth-edge check rejects when it always judges.
  std::vector<int> rejected;
  for (int x = 85; x <= 115; ++x) {
    const double start = x < 100 ? 12.0 : 10.5;
    if (RefineDisparity(pair, {static_cast<double>(x), 60}, start, always).status ==
        SubpixelStatus::kDepthEdge) {
      rejected.push_back(x);
    }
  }
  ASSERT_FALSE(rejected.empty());
  // A gate no small window can pass turns the check off for exactly those points.
  SubpixelOptions never = always;
  never.center_window_min_zncc = 1.0;
  for (int x : rejected) {
    const double start = x < 100 ? 12.0 : 10.5;
    EXPECT_NE(RefineDisparity(pair, {static_cast<double>(x), 60}, start, never).status,
              SubpixelStatus::kDepthEdge)
        << x;
  }
  // On clean texture the small window correlates well, so the default gate still judges.
  const SubpixelOptions defaults;
  int judged = 0;
  for (int x : rejected) {
    const double start = x < 100 ? 12.0 : 10.5;
    judged += RefineDisparity(pair, {static_cast<double>(x), 60}, start, defaults).status ==
              SubpixelStatus::kDepthEdge;
  }
  EXPECT_GT(judged, 0);
}

TEST(SubpixelTest, RectifyPairOfAnIdealRigIsTheIdentity) {
  const StereoCalibration c = IdealCalibration();
  RectificationOptions margin;
  margin.refine_margin_px = 8;
  const StereoRig rig(c, margin);
  const RectifiedPair src = ShiftedPair(5.0);
  cv::Mat left8, right8;
  src.left.convertTo(left8, CV_8U);
  src.right.convertTo(right8, CV_8U);
  const RectifiedPair out = RectifyPair(rig, left8, right8);
  ASSERT_EQ(out.left.type(), CV_32FC1);
  // The images extend refine_margin_px beyond the frame; inside it they are the input.
  const int m = rig.options().refine_margin_px;
  ASSERT_EQ(out.left.size(), cv::Size(200 + 2 * m, 120 + 2 * m));
  EXPECT_EQ(out.origin, cv::Point2d(m, m));
  cv::Mat left_f;
  left8.convertTo(left_f, CV_32F);
  EXPECT_LT(cv::norm(out.left(cv::Rect(m, m, 200, 120)), left_f, cv::NORM_INF), 1e-3);
  EXPECT_EQ(cv::countNonZero(out.left(cv::Rect(0, 0, m, 120))), 0);  // the margin is off-image
  EXPECT_THROW(RectifyPair(rig, left8, cv::Mat(10, 10, CV_8U)), InputError);
  EXPECT_THROW(RectifyPair(rig, cv::Mat(120, 200, CV_8UC3), right8), InputError);
}

TEST(SubpixelTest, MarginKeepsMatchesWhoseRightPointLeavesTheFrame) {
  // A rig whose right camera is rotated: rectification moves part of the right image beyond the
  // frame's left edge. A match there keeps its windows in the margin and is refined; a window on
  // pixels no camera saw is still out of the image.
  StereoCalibration c = IdealCalibration();
  cv::Rodrigues(cv::Vec3d(0, 0.06, 0), c.R);  // about 18 px of horizontal shift
  const RectifiedPair src = ShiftedPair(0.0);
  cv::Mat left8, right8;
  src.left.convertTo(left8, CV_8U);
  src.right.convertTo(right8, CV_8U);
  RectificationOptions margin;
  margin.refine_margin_px = 64;
  const StereoRig rig(c, margin), rig0(c);
  const RectifiedPair with = RectifyPair(rig, left8, right8);
  const RectifiedPair without = RectifyPair(rig0, left8, right8);
  // Right pixel (20, 60) of the original image, in rectified frame coordinates: its windows lie
  // on the image, but less than a window from the frame's left edge.
  const cv::Point2d right_rect = rig.RightToRectified({{20.0, 60.0}})[0];
  const cv::Point2d left_rect = rig.LeftToRectified({{40.0, 60.0}})[0];
  ASSERT_LT(right_rect.x, 11.0);
  const double d = left_rect.x - right_rect.x;
  EXPECT_EQ(RefineDisparity(without, left_rect, d, {}).status, SubpixelStatus::kOutOfImage);
  const SubpixelMatch m = RefineDisparity(with, left_rect, d, {});
  EXPECT_NE(m.status, SubpixelStatus::kOutOfImage);
  // Far beyond the content (the margin's black): still out of the image.
  EXPECT_EQ(RefineDisparity(with, {left_rect.x - 30, left_rect.y}, d + 30, {}).status,
            SubpixelStatus::kOutOfImage);
}

TEST(SubpixelTest, PairRectifierReusesOneRigsMapsForEveryPair) {
  // A distorted, rotated rig: the maps are not the identity, so a wrong map would show.
  StereoCalibration c;
  c.image_width = 200;
  c.image_height = 120;
  c.K1 = cv::Matx33d(300, 0, 101.5, 0, 305, 58.0, 0, 0, 1);
  c.K2 = cv::Matx33d(298, 0, 97.0, 0, 301, 61.5, 0, 0, 1);
  c.D1 = {-0.12, 0.03, 0.001, -0.002, 0};
  c.D2 = {-0.10, 0.02, -0.001, 0.001, 0};
  cv::Rodrigues(cv::Vec3d(0.01, -0.02, 0.005), c.R);
  c.T = {-0.1, 0.002, 0.001};
  const StereoRig rig(c);
  const PairRectifier rectifier(rig);
  for (const double shift : {3.0, 7.5}) {
    const RectifiedPair src = ShiftedPair(shift);
    cv::Mat left8, right8;
    src.left.convertTo(left8, CV_8U);
    src.right.convertTo(right8, CV_8U);
    const RectifiedPair once = RectifyPair(rig, left8, right8);
    const RectifiedPair shared = rectifier.Rectify(left8, right8);
    EXPECT_EQ(cv::norm(shared.left, once.left, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(shared.right, once.right, cv::NORM_INF), 0.0);
    cv::Mat left_f;
    left8.convertTo(left_f, CV_32F);
    const int m = rig.options().refine_margin_px;
    EXPECT_GT(cv::norm(shared.left(cv::Rect(m, m, 200, 120)), left_f, cv::NORM_INF),
              1.0);  // really rectified
  }
  EXPECT_THROW(rectifier.Rectify(cv::Mat(10, 10, CV_8U), cv::Mat(10, 10, CV_8U)), InputError);
}

TEST(SubpixelTest, AlignRightPutsAMisalignedRightImageOnTheLeftRows) {
  // An exactly rectified rig whose right image is off by 0.6 px plus 0.4 px across its width
  // (what a calibration a little off leaves): AlignRight must bring it back onto the rows.
  const StereoCalibration c = IdealCalibration();
  const StereoRig rig(c);
  const PairRectifier rectifier(rig);
  const RowOffset offset{0.6, 0.4 / 200, 0};
  const double d = 7.25;
  cv::Mat left8(120, 200, CV_8U), right8(120, 200, CV_8U), truth(120, 200, CV_32F);
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 200; ++x) {
      left8.at<uchar>(y, x) = cv::saturate_cast<uchar>(SinusoidTexture(x, y));
      // right(x, y + offset(x)) shows what the left image has at (x + d, y).
      right8.at<uchar>(y, x) =
          cv::saturate_cast<uchar>(SinusoidTexture(x + d, y - offset.Offset(x, 0)));
      truth.at<float>(y, x) = static_cast<float>(SinusoidTexture(x + d, y));
    }
  }
  RectifiedPair pair = rectifier.Rectify(left8, right8);
  const cv::Rect inner(10, 10, 180, 100);
  const double before = cv::mean(cv::abs(pair.right(inner) - truth(inner)))[0];
  const cv::Mat left_before = pair.left.clone();
  rectifier.AlignRight(&pair, right8, offset);
  const double after = cv::mean(cv::abs(pair.right(inner) - truth(inner)))[0];
  EXPECT_GT(before, 5.0);
  EXPECT_LT(after, 1.0);
  EXPECT_EQ(cv::norm(pair.left, left_before, cv::NORM_INF), 0.0);  // the left image stays
  // The spline coefficients follow the aligned image.
  RectifiedPair copy = pair;
  copy.ComputeSplineCoefficients();
  EXPECT_EQ(cv::norm(copy.right_spline, pair.right_spline, cv::NORM_INF), 0.0);
  // The bottom rows now sample below the right image: a window there is out of the image.
  EXPECT_EQ(RefineDisparity(pair, {100.0, 117.0}, d, {}).status, SubpixelStatus::kOutOfImage);
  EXPECT_EQ(RefineDisparity(pair, {100.0, 60.0}, d, {}).status, SubpixelStatus::kRefined);
}

}  // namespace
}  // namespace reefmesh
