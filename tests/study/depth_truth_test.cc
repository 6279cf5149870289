// Ground-truth depth from a disparity map (with the principal-point offset), a depth map and a
// synthetic dive's height grid; the accuracy score.
#include "study/depth_truth.h"

#include <gtest/gtest.h>

#include <cmath>

namespace reefmesh {
namespace {

StereoCalibration Rig(double f, double cx1, double cx2, double baseline) {
  StereoCalibration c;
  c.image_width = 64;
  c.image_height = 48;
  c.K1 = cv::Matx33d(f, 0, cx1, 0, f, 24, 0, 0, 1);
  c.K2 = cv::Matx33d(f, 0, cx2, 0, f, 24, 0, 0, 1);
  c.D1 = c.D2 = {0, 0, 0, 0, 0};
  c.T = cv::Vec3d(-baseline, 0, 0);
  return c;
}

TEST(DepthTruth, DisparityUsesFocalBaselineAndPrincipalPointOffset) {
  cv::Mat d(48, 64, CV_64F, cv::Scalar(20.25));  // quarter pixels: bilinear reading
  d.at<double>(10, 10) = 0;                      // unknown
  const DepthTruth t = DepthTruth::FromDisparity(d, Rig(500, 30, 32, 0.2));
  const auto z = t.DepthsAt({{20, 20}, {10, 10}, {-5, 3}, {20.5, 20.5}});
  ASSERT_TRUE(z[0]);
  EXPECT_NEAR(*z[0], 500 * 0.2 / (20.25 + 2), 1e-12);  // doffs = cx2 - cx1 = 2
  EXPECT_FALSE(z[1]);
  EXPECT_FALSE(z[2]);
  EXPECT_TRUE(z[3]);
}

TEST(DepthTruth, DisparityDoesNotBlendAcrossDepthEdges) {
  cv::Mat d(48, 64, CV_64F, cv::Scalar(10.5));
  d.colRange(32, 64).setTo(30.5);
  const DepthTruth t = DepthTruth::FromDisparity(d, Rig(100, 32, 32, 0.1));
  const auto z = t.DepthsAt({{31.4, 5}, {31.6, 5}, {20.5, 5}});
  EXPECT_NEAR(*z[0], 10 / 10.5, 1e-12);  // nearest pixel: the left side
  EXPECT_NEAR(*z[1], 10 / 30.5, 1e-12);
  EXPECT_NEAR(*z[2], 10 / 10.5, 1e-12);
}

TEST(DepthTruth, DepthMapAndScore) {
  cv::Mat m(48, 64, CV_64F, cv::Scalar(2.0));
  const DepthTruth t = DepthTruth::FromDepth(m);
  const std::vector<cv::Point2d> px = {{1, 1}, {2, 2}, {3, 3}, {4, 4}, {70, 4}};
  const DepthAccuracy a = ScoreDepths(px, {2.01, 2.05, 2.5, -1.0, 2.0}, t);
  EXPECT_EQ(a.points, 5);
  EXPECT_EQ(a.compared, 4);  // (70, 4) is outside
  EXPECT_EQ(a.within_1pct, 1);
  EXPECT_EQ(a.within_5pct, 2);  // 2.05 is 2.5% off
  EXPECT_EQ(a.wrong(), 2);      // 25% off and behind the camera
  EXPECT_NEAR(a.median_error_pct, 0.5 * (2.5 + 25.0), 1e-9);
  // Signed: -150, +0.5, +2.5, +25 %.
  EXPECT_NEAR(a.median_signed_error_pct, 0.5 * (0.5 + 2.5), 1e-9);
  // Behind the camera is wrong but finite: |-1 - 2| / 2 = 150%.
  const DepthAccuracy behind = ScoreDepths({{1, 1}}, {-1.0}, t);
  EXPECT_EQ(behind.wrong(), 1);
  EXPECT_NEAR(behind.median_error_pct, 150.0, 1e-9);
  EXPECT_NEAR(behind.median_signed_error_pct, -150.0, 1e-9);
}

// A camera 3 m above a plane z = 0.5, tilted 20 degrees about its x axis: ray casting must give
// the depth of the plane along each pixel's ray.
TEST(DepthTruth, SyntheticDiveCastsTheLeftRayOntoTheHeightGrid) {
  HeightGrid g;
  g.rows = g.cols = 201;
  g.origin_x_m = g.origin_y_m = -10;
  g.spacing_m = 0.1;
  g.height_m.assign(static_cast<size_t>(g.rows) * g.cols, 0.5f);
  const double a = 20 * M_PI / 180;
  // Camera looking down (z_cam = -z_world), x_cam = x_world, then tilted about x_cam.
  const cv::Matx33d down(1, 0, 0, 0, -1, 0, 0, 0, -1);
  const cv::Matx33d tilt(1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a));
  const cv::Matx33d r = down * tilt;  // world_from_camera rotation
  cv::Matx44d pose = cv::Matx44d::eye();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) pose(i, j) = r(i, j);
  }
  pose(0, 3) = 1.0;
  pose(2, 3) = 3.5;
  const StereoCalibration calib = Rig(50, 32, 32, 0.1);
  const DepthTruth t = DepthTruth::FromSyntheticDive(g, pose, calib);
  const std::vector<cv::Point2d> px = {{32, 24}, {5, 40}, {60, 3}};
  const auto z = t.DepthsAt(px);
  for (size_t i = 0; i < px.size(); ++i) {
    ASSERT_TRUE(z[i]) << i;
    const cv::Vec3d ray_cam((px[i].x - 32) / 50, (px[i].y - 24) / 50, 1);
    const cv::Vec3d ray_world = r * ray_cam;
    const double expected = (0.5 - 3.5) / ray_world[2];  // ray parameter at the plane = depth
    EXPECT_NEAR(*z[i], expected, 1e-6) << i;
  }
}

}  // namespace
}  // namespace reefmesh
