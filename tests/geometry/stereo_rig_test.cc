#include "geometry/stereo_rig.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "synthetic_rig.h"

namespace reefmesh {
namespace {

using testing::RandomScene;
using testing::SyntheticCalibration;

TEST(StereoRigTest, TrueMatchesShareARectifiedRowAndGiveTheirDepth) {
  const StereoRig rig(SyntheticCalibration());
  const auto scene = RandomScene(rig, 300, 0.8, 8.0, 1);
  const auto left_rect = rig.LeftToRectified(scene.left_px);
  const auto right_rect = rig.RightToRectified(scene.right_px);
  double worst_row = 0, worst_depth = 0;
  for (size_t i = 0; i < scene.left_px.size(); ++i) {
    worst_row = std::max(worst_row, std::abs(left_rect[i].y - right_rect[i].y));
    // Depth in the rectified left frame from the disparity.
    const double z_rect = (rig.rect_from_left() * scene.points_in_left[i])[2];
    const double d = left_rect[i].x - right_rect[i].x;
    const double z = rig.rectified_focal_px() * rig.rectified_baseline_m() / d;
    worst_depth = std::max(worst_depth, std::abs(z - z_rect) / z_rect);
  }
  EXPECT_LT(worst_row, 1e-6);
  EXPECT_LT(worst_depth, 1e-8);
  EXPECT_NEAR(rig.rectified_baseline_m(), rig.calibration().baseline_m(), 1e-12);
}

TEST(StereoRigTest, RectificationRoundTripsToOriginalPixels) {
  const StereoRig rig(SyntheticCalibration());
  const auto scene = RandomScene(rig, 200, 0.8, 8.0, 2);
  const auto left_back = rig.RectifiedToLeft(rig.LeftToRectified(scene.left_px));
  const auto right_back = rig.RectifiedToRight(rig.RightToRectified(scene.right_px));
  for (size_t i = 0; i < scene.left_px.size(); ++i) {
    ASSERT_LT(cv::norm(left_back[i] - scene.left_px[i]), 1e-6) << i;
    ASSERT_LT(cv::norm(right_back[i] - scene.right_px[i]), 1e-6) << i;
  }
}

TEST(StereoRigTest, NormalizeUndoesProjection) {
  const StereoRig rig(SyntheticCalibration());
  const auto scene = RandomScene(rig, 200, 0.8, 8.0, 3);
  const auto left_n = rig.NormalizeLeft(scene.left_px);
  const auto right_n = rig.NormalizeRight(scene.right_px);
  for (size_t i = 0; i < scene.left_px.size(); ++i) {
    const cv::Vec3d X = scene.points_in_left[i];
    const cv::Vec3d Y = rig.RightFromLeft(X);
    ASSERT_LT(cv::norm(left_n[i] - cv::Point2d(X[0] / X[2], X[1] / X[2])), 1e-9) << i;
    ASSERT_LT(cv::norm(right_n[i] - cv::Point2d(Y[0] / Y[2], Y[1] / Y[2])), 1e-9) << i;
  }
}

TEST(StereoRigTest, RejectsUnusableCalibration) {
  StereoCalibration c = SyntheticCalibration();
  c.T = {0, 0, 0};
  EXPECT_THROW(StereoRig{c}, InputError);
  c = SyntheticCalibration();
  c.R(0, 0) = 2;
  EXPECT_THROW(StereoRig{c}, InputError);
  c = SyntheticCalibration();
  c.D1 = {0.1, 0.2, 0.3};
  EXPECT_THROW(StereoRig{c}, InputError);
  c = SyntheticCalibration();
  c.K2(0, 0) = -5;
  EXPECT_THROW(StereoRig{c}, InputError);
  c = SyntheticCalibration();
  c.image_width = 0;
  EXPECT_THROW(StereoRig{c}, InputError);
  c = SyntheticCalibration();
  c.T = {0.001, -0.12, 0};  // one camera above the other
  EXPECT_THROW(StereoRig{c}, InputError);
  RectificationOptions o;
  o.alpha = 3;
  EXPECT_THROW(StereoRig(SyntheticCalibration(), o), InputError);
  EXPECT_NE(o.Check().message().find("alpha = 3"), std::string::npos) << o.Check().message();
}

}  // namespace
}  // namespace reefmesh
