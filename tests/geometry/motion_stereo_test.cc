#include "geometry/motion_stereo.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "util/status.h"

namespace reefmesh {
namespace {

// One camera, 480x270 (the default matching size: no scaling), no distortion.
const cv::Size kSize(480, 270);
const cv::Matx33d kK(400, 0, 239.5, 0, 400, 134.5, 0, 0, 1);
const std::vector<double> kNoDistortion = {0, 0, 0, 0, 0};

// The floor in the reference frame: Z = z0 + gx X + gy Y (a tilted plane, so depth varies).
struct Plane {
  double z0 = 2.0, gx = 0.25, gy = 0.1;
  double DepthAt(double x, double y) const { return z0 + gx * x + gy * y; }
};

// Band-limited random albedo on the plane's (X, Y), 4 mm per texel over 4 m x 4 m.
cv::Mat Albedo() {
  cv::Mat noise(1000, 1000, CV_32F);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat albedo;
  cv::GaussianBlur(noise, albedo, cv::Size(0, 0), 2.0);
  cv::normalize(albedo, albedo, 0, 255, cv::NORM_MINMAX);
  return albedo;
}

// The plane seen by the camera whose centre is `centre_in_ref` and orientation `ref_from_cam`.
cv::Mat Render(const cv::Mat& albedo, const Plane& plane, const cv::Matx33d& ref_from_cam,
               const cv::Vec3d& centre_in_ref) {
  cv::Mat map_x(kSize, CV_32F), map_y(kSize, CV_32F);
  const cv::Matx33d k_inv = kK.inv();
  for (int v = 0; v < kSize.height; ++v) {
    for (int u = 0; u < kSize.width; ++u) {
      const cv::Vec3d ray = ref_from_cam * (k_inv * cv::Vec3d(u, v, 1));
      const cv::Vec3d& c = centre_in_ref;
      const double s = (plane.z0 + plane.gx * c[0] + plane.gy * c[1] - c[2]) /
                       (ray[2] - plane.gx * ray[0] - plane.gy * ray[1]);
      const cv::Vec3d p = c + s * ray;
      map_x.at<float>(v, u) = static_cast<float>((p[0] + 2.0) / 0.004);
      map_y.at<float>(v, u) = static_cast<float>((p[1] + 2.0) / 0.004);
    }
  }
  cv::Mat image, image8;
  cv::remap(albedo, image, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  image.convertTo(image8, CV_8U);
  return image8;
}

struct Views {
  cv::Mat ref, other;
  cv::Matx33d other_from_ref_r;
  cv::Vec3d other_from_ref_t;
};

// The reference camera at the origin; the other one moved by `centre_in_ref` and turned by a
// small rotation `rvec` (ref_from_other).
Views MakeViews(const Plane& plane, const cv::Vec3d& centre_in_ref,
                const cv::Vec3d& rvec = {0, 0, 0}) {
  const cv::Mat albedo = Albedo();
  cv::Matx33d ref_from_other;
  cv::Rodrigues(rvec, ref_from_other);
  Views v;
  v.ref = Render(albedo, plane, cv::Matx33d::eye(), {0, 0, 0});
  v.other = Render(albedo, plane, ref_from_other, centre_in_ref);
  v.other_from_ref_r = ref_from_other.t();
  v.other_from_ref_t = -(v.other_from_ref_r * centre_in_ref);
  return v;
}

MotionStereoPoints Match(const Views& v, const MotionStereoOptions& options = {}) {
  return ComputeMotionStereo(v.ref, v.ref, v.other, kK, kNoDistortion, kSize, v.other_from_ref_r,
                             v.other_from_ref_t, 1.5, 2.5, options);
}

// Median and largest-but-1% relative distance of the points from the plane, along depth.
std::pair<double, double> PlaneErrors(const MotionStereoPoints& out, const Plane& plane) {
  std::vector<double> e;
  for (const cv::Vec3f& p : out.points_in_ref)
    e.push_back(std::abs(p[2] - plane.DepthAt(p[0], p[1])) / plane.DepthAt(p[0], p[1]));
  std::sort(e.begin(), e.end());
  return {e[e.size() / 2], e[static_cast<size_t>(0.99 * static_cast<double>(e.size() - 1))]};
}

class MotionStereoDirectionTest : public ::testing::TestWithParam<cv::Vec3d> {};

// Forward and backward along the image's y axis (a transect), and sideways: each rectifies
// differently (turned, turned the other way, as is, mirrored), and each must give the plane back.
TEST_P(MotionStereoDirectionTest, TiltedPlaneComesBackAtItsDepth) {
  const Plane plane;
  const Views v = MakeViews(plane, GetParam(), {0.01, -0.015, 0.02});
  const MotionStereoPoints out = Match(v);
  ASSERT_EQ(out.status, MotionStereoStatus::kOk);
  ASSERT_EQ(out.points_in_ref.size(), out.colors.size());
  ASSERT_EQ(out.points_in_ref.size(), out.ref_px.size());
  // The views overlap over about 70 % of the image (a 0.35 m move at 2 m over a 1.2 m x 0.7 m
  // footprint), sampled every 2nd pixel: 0.7 x 240 x 135 = 22700 points at best.
  EXPECT_GT(out.points_in_ref.size(), 12000u);
  const auto [median, p99] = PlaneErrors(out, plane);
  EXPECT_LT(median, 0.004);  // 0.2 % measured: SGBM's sub-pixel step is biased by about 0.15 px
  EXPECT_LT(p99, 0.02) << "median " << median;
  // Each point projects to its reference pixel, and its colour is that pixel's.
  std::vector<cv::Point2d> px;
  std::vector<cv::Vec3d> points(out.points_in_ref.begin(), out.points_in_ref.end());
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(kK),
                    cv::Mat(kNoDistortion), px);
  for (size_t i = 0; i < px.size(); i += 97) {
    ASSERT_NEAR(px[i].x, out.ref_px[i].x, 1e-3);
    ASSERT_NEAR(px[i].y, out.ref_px[i].y, 1e-3);
    const cv::Point q(static_cast<int>(std::lround(px[i].x)),
                      static_cast<int>(std::lround(px[i].y)));
    ASSERT_EQ(out.colors[i], cv::Vec3b::all(v.ref.at<uchar>(q)));
  }
}

INSTANTIATE_TEST_SUITE_P(Directions, MotionStereoDirectionTest,
                         ::testing::Values(cv::Vec3d(0, 0.35, 0), cv::Vec3d(0, -0.35, 0),
                                           cv::Vec3d(0.35, 0, 0), cv::Vec3d(-0.35, 0, 0)));

// The reason for motion stereo: the left edge strip of a left image, which the right camera of
// a horizontal rig never sees, gets points from a move along y.
TEST(MotionStereoTest, TheLeftEdgeStripGetsPoints) {
  const Plane plane;
  const MotionStereoPoints out = Match(MakeViews(plane, {0, 0.35, 0}));
  const auto in_strip = std::count_if(out.ref_px.begin(), out.ref_px.end(),
                                      [](const cv::Point2f& p) { return p.x < 40; });
  // 20 of the strip's columns (every 2nd) over the 70 % of rows that overlap: about 1900.
  EXPECT_GT(in_strip, 1000);
}

TEST(MotionStereoTest, ShortMotionOrDeepReliefIsSkippedWithAStatus) {
  const Plane plane;
  // 5 cm at 2 m: 1.4 degrees, under the default 4.
  EXPECT_EQ(Match(MakeViews(plane, {0, 0.05, 0})).status, MotionStereoStatus::kShortBaseline);
  MotionStereoOptions few;
  few.max_disparities = 32;  // 1.5-2.5 m, widened by 30 %, need 96 disparities here
  const MotionStereoPoints out = Match(MakeViews(plane, {0, 0.35, 0}), few);
  EXPECT_EQ(out.status, MotionStereoStatus::kTooManyDisparities);
  EXPECT_TRUE(out.points_in_ref.empty());
}

TEST(MotionStereoTest, BadOptionsAndInputsNameWhatIsWrong) {
  const Views v = MakeViews(Plane{}, {0, 0.35, 0});
  MotionStereoOptions even;
  even.block_size = 4;
  try {
    Match(v, even);
    FAIL() << "an even block size must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("map.motion_stereo.block_size = 4"), std::string::npos)
        << e.what();
  }
  const cv::Mat small(100, 100, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(ComputeMotionStereo(small, small, small, kK, kNoDistortion, kSize,
                                   v.other_from_ref_r, v.other_from_ref_t, 1.5, 2.5, {}),
               InputError);
  EXPECT_THROW(ComputeMotionStereo(v.ref, v.ref, v.other, kK, kNoDistortion, kSize,
                                   v.other_from_ref_r, v.other_from_ref_t, 2.5, 1.5, {}),
               InputError);
}

// Hand-made stereo points on a 64 x 32 matching size, 4 px cells: depth 2 m over the left half
// (x < 32), 3 m on column 40; nothing right of it, where only the support check applies.
TEST(MotionStereoCheckTest, PointsAgreeWithTheStereoDepthOfTheirCellOrOfTheNearestPoints) {
  std::vector<cv::Point2f> px;
  std::vector<float> depth_m;
  for (int y = 1; y < 32; y += 4) {
    for (int x = 1; x < 32; x += 4) {
      px.emplace_back(static_cast<float>(x), static_cast<float>(y));
      depth_m.push_back(2.0f);
    }
    px.emplace_back(40.0f, static_cast<float>(y));
    depth_m.push_back(3.0f);
  }
  const cv::Size size(64, 32);
  MotionStereoOptions o;
  o.agreement_cell_px = 4;
  o.max_stereo_disagreement = 0.03;
  o.max_support_disagreement = 0.05;
  o.support_count = 3;
  const MotionStereoCheck check(px, depth_m, size, o);
  // In a stereo cell: within 3 % of 2 m.
  EXPECT_EQ(check.Check({9, 9}, 2.05), MotionPointStatus::kFused);
  EXPECT_EQ(check.Check({9, 9}, 2.10), MotionPointStatus::kStereoDisagrees);
  // No stereo point in the cell: the three nearest lie on column 40 (3 m), not in the left half.
  EXPECT_EQ(check.Check({46, 13}, 3.10), MotionPointStatus::kFused);
  EXPECT_EQ(check.Check({46, 13}, 3.20), MotionPointStatus::kSupportDisagrees);
  EXPECT_EQ(check.Check({46, 13}, 2.00), MotionPointStatus::kSupportDisagrees);
  EXPECT_EQ(check.Check({-3, 13}, 2.00), MotionPointStatus::kOutside);
  EXPECT_EQ(check.Check({13, 40}, 2.00), MotionPointStatus::kOutside);
  // fill_cell_px: a stereo cell is left to stereo; elsewhere the support check still applies.
  MotionStereoOptions fill = o;
  fill.fill_cell_px = 4;
  const MotionStereoCheck fill_check(px, depth_m, size, fill);
  EXPECT_EQ(fill_check.Check({9, 9}, 2.0), MotionPointStatus::kStereoCovered);
  EXPECT_EQ(fill_check.Check({46, 13}, 2.0), MotionPointStatus::kSupportDisagrees);
  // Both checks off: everything inside is fused.
  MotionStereoOptions off = o;
  off.max_stereo_disagreement = 0;
  off.max_support_disagreement = 0;
  const MotionStereoCheck off_check(px, depth_m, size, off);
  EXPECT_EQ(off_check.Check({9, 9}, 2.5), MotionPointStatus::kFused);
  EXPECT_EQ(off_check.Check({46, 13}, 2.0), MotionPointStatus::kFused);
  // Without stereo points nothing can disagree.
  const MotionStereoCheck none({}, {}, size, o);
  EXPECT_EQ(none.Check({46, 13}, 9.0), MotionPointStatus::kFused);
  EXPECT_THROW(MotionStereoCheck(px, {1.0f}, size, o), InputError);
  MotionStereoOptions no_cells = o;
  no_cells.agreement_cell_px = 0;
  EXPECT_THROW(MotionStereoCheck(px, depth_m, size, no_cells), InputError);
}

}  // namespace
}  // namespace reefmesh
