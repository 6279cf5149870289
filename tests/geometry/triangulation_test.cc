#include "geometry/triangulation.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "synthetic_rig.h"

namespace reefmesh {
namespace {

using testing::AddNoise;
using testing::RandomScene;
using testing::SyntheticCalibration;

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(TriangulationTest, RecoversExactPointsWithoutNoise) {
  const StereoRig rig(SyntheticCalibration());
  const auto scene = RandomScene(rig, 500, 0.5, 10.0, 11);
  for (const bool refine : {false, true}) {
    TriangulationOptions o;
    o.refine = refine;
    const TriangulationResult r = Triangulate(rig, scene.left_px, scene.right_px, o);
    ASSERT_EQ(r.points.size(), scene.left_px.size());
    EXPECT_EQ(r.count(PointStatus::kValid), 500);
    double worst = 0, worst_reproj = 0;
    for (size_t i = 0; i < r.points.size(); ++i) {
      worst = std::max(worst, cv::norm(r.points[i].point_in_left - scene.points_in_left[i]));
      worst_reproj = std::max(worst_reproj, r.points[i].reprojection_error_px);
    }
    EXPECT_LT(worst, 1e-6) << "refine=" << refine;
    EXPECT_LT(worst_reproj, 1e-6) << "refine=" << refine;
  }
}

TEST(TriangulationTest, HalfPixelNoiseGivesSmallDepthErrorAndRefinementHelps) {
  const StereoRig rig(SyntheticCalibration());
  auto scene = RandomScene(rig, 2000, 0.5, 3.0, 12);
  AddNoise(scene.left_px, 0.5, 13);
  AddNoise(scene.right_px, 0.5, 14);
  TriangulationOptions linear;
  linear.refine = false;
  const TriangulationResult lin = Triangulate(rig, scene.left_px, scene.right_px, linear);
  const TriangulationResult ref = Triangulate(rig, scene.left_px, scene.right_px, {});
  std::vector<double> rel_err, reproj_lin, reproj_ref;
  for (size_t i = 0; i < ref.points.size(); ++i) {
    const double z = scene.points_in_left[i][2];
    rel_err.push_back(std::abs(ref.points[i].point_in_left[2] - z) / z);
    reproj_lin.push_back(lin.points[i].reprojection_error_px);
    reproj_ref.push_back(ref.points[i].reprojection_error_px);
  }
  // Depth noise of disparity noise ~0.7 px at <= 3 m, f = 800 px, b = 0.12 m: a few per cent.
  EXPECT_LT(Median(rel_err), 0.01);
  EXPECT_GE(ref.count(PointStatus::kValid), 1990);
  EXPECT_LE(Median(reproj_ref), Median(reproj_lin));
  EXPECT_LT(Median(reproj_ref), 0.5);
}

TEST(TriangulationTest, StatusesForBadPoints) {
  const StereoRig rig(SyntheticCalibration());
  TriangulationOptions o;
  o.max_depth_m = 5.0;
  // valid, behind the camera, too far, low parallax (with a large max depth), high reprojection.
  const std::vector<cv::Vec3d> X = {
      {0.2, 0.1, 2.0}, {0.1, 0.05, -2.0}, {0.3, -0.2, 8.0}, {1.0, 2.0, 600.0}, {-0.3, 0.2, 3.0}};
  std::vector<cv::Point2d> left = rig.ProjectLeft(X), right = rig.ProjectRight(X);
  right[4].y += 8.0;
  const TriangulationResult r = Triangulate(rig, left, right, o);
  EXPECT_EQ(r.points[0].status, PointStatus::kValid);
  EXPECT_EQ(r.points[1].status, PointStatus::kBehindCamera);
  EXPECT_EQ(r.points[2].status, PointStatus::kTooFar);
  EXPECT_EQ(r.points[3].status, PointStatus::kTooFar);
  EXPECT_EQ(r.points[4].status, PointStatus::kHighReprojError);
  EXPECT_GT(r.points[4].reprojection_error_px, o.max_reprojection_error_px);
  o.max_depth_m = 1e4;
  const TriangulationResult far = Triangulate(rig, left, right, o);
  EXPECT_EQ(far.points[3].status, PointStatus::kLowParallax);
  EXPECT_LT(far.points[3].parallax_deg, o.min_parallax_deg);
  EXPECT_NEAR(far.points[3].point_in_left[2], 600.0, 1e-3);
  EXPECT_EQ(far.count(PointStatus::kValid), 2);  // the 8 m point is valid now
  EXPECT_EQ(far.count(PointStatus::kLowParallax), 1);
  EXPECT_EQ(far.count(PointStatus::kBehindCamera), 1);
  EXPECT_EQ(far.count(PointStatus::kHighReprojError), 1);
}

TEST(TriangulationTest, ParallelRaysAreTooFarNotACrash) {
  StereoCalibration c = SyntheticCalibration();
  c.D1.clear();
  c.D2.clear();
  c.K2 = c.K1;
  c.R = cv::Matx33d::eye();
  c.T = {-0.1, 0, 0};
  const StereoRig rig(c);
  // Same pixel in both views of a rig without rotation: rays are parallel.
  const TriangulationResult r =
      Triangulate(rig, std::vector<cv::Point2d>{{300, 200}}, {{300, 200}}, TriangulationOptions{});
  EXPECT_NE(r.points[0].status, PointStatus::kValid);
}

TEST(TriangulationTest, RejectsBadInput) {
  const StereoRig rig(SyntheticCalibration());
  EXPECT_THROW(Triangulate(rig, std::vector<cv::Point2d>{{1, 2}}, {}, TriangulationOptions{}),
               InputError);
  TriangulationOptions o;
  o.max_depth_m = -1;
  EXPECT_NE(o.Check().message().find("max_depth_m = -1"), std::string::npos);
  EXPECT_THROW(Triangulate(rig, std::vector<cv::Point2d>{}, {}, o), InputError);
  o = {};
  o.min_parallax_deg = 200;
  EXPECT_NE(o.Check().message().find("min_parallax_deg = 200"), std::string::npos);
}

}  // namespace
}  // namespace reefmesh
