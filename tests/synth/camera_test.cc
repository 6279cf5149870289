// The synthetic rig matches OpenCV: projection equals cv::projectPoints, and a surface point seen
// in both (distorted) views triangulates back to itself through calib.yaml's K, D, R, T.
#include "synth/camera.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "synth/seafloor.h"

namespace reefmesh::synth {
namespace {

TEST(CameraTest, ProjectionMatchesOpenCv) {
  const StereoRigModel rig = MakeStereoRig(SynthCameraOptions{});
  const StereoCalibration calib = ToCalibration(rig);
  std::vector<cv::Point3d> points;
  for (double x = -0.9; x <= 0.9; x += 0.3) {
    for (double y = -0.5; y <= 0.5; y += 0.25) points.emplace_back(x, y, 2.0);
  }
  std::vector<cv::Point2d> cv_uv;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(calib.K1), calib.D1,
                    cv_uv);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d uv =
        rig.left.Project(Eigen::Vector3d(points[i].x, points[i].y, points[i].z));
    EXPECT_NEAR(uv.x(), cv_uv[i].x, 1e-9);
    EXPECT_NEAR(uv.y(), cv_uv[i].y, 1e-9);
    const Eigen::Vector2d back = rig.left.UndistortPixel(uv);
    EXPECT_NEAR(back.x(), points[i].x / 2.0, 1e-10);
    EXPECT_NEAR(back.y(), points[i].y / 2.0, 1e-10);
  }
}

TEST(CameraTest, CalibrationIsValidWithTheChosenBaseline) {
  SynthCameraOptions o;
  o.baseline_m = 0.14;
  const StereoCalibration calib = ToCalibration(MakeStereoRig(o));
  EXPECT_TRUE(ValidateStereoCalibration(calib).ok());
  EXPECT_NEAR(calib.baseline_m(), 0.14, 0.005);
  EXPECT_LT(calib.T[0], 0);  // right camera to the left camera's +x: T = -R C
}

TEST(CameraTest, SurfacePointTriangulatesWithinOneMillimetreAtTwoMetres) {
  SynthOptions options;
  const StereoRigModel rig = MakeStereoRig(options.camera);
  const StereoCalibration calib = ToCalibration(rig);
  const Extent extent{-3, 5, -3, 3};
  SeafloorModel model(options.seafloor, 11, extent);
  HeightGrid grid = MakeHeightGrid(extent, 0.01);
  FillHeightRows(model, grid, 0, grid.rows);
  FinishHeightGrid(grid);
  const Trajectory trajectory(options, 11);
  const Eigen::Isometry3d world_from_left = trajectory.WorldFromLeft(1.0);
  const Eigen::Isometry3d left_from_world = world_from_left.inverse();

  std::vector<Eigen::Vector3d> truth_in_left;
  std::vector<cv::Point2d> uv_left, uv_right;
  for (int v = 60; v < 700; v += 80) {
    for (int u = 200; u < 1200; u += 100) {  // inside the stereo overlap
      const Eigen::Vector2d xy = rig.left.UndistortPixel(Eigen::Vector2d(u + 0.37, v + 0.61));
      const Eigen::Vector3d dir = world_from_left.linear() * Eigen::Vector3d(xy.x(), xy.y(), 1);
      const auto hit = IntersectRay(grid, world_from_left.translation(), dir.normalized());
      ASSERT_TRUE(hit.has_value());
      const Eigen::Vector3d in_left = left_from_world * hit->point_m;
      const Eigen::Vector3d in_right = rig.right_from_left * in_left;
      ASSERT_GT(in_right.z(), 0);
      const Eigen::Vector2d l = rig.left.Project(in_left), r = rig.right.Project(in_right);
      truth_in_left.push_back(in_left);
      uv_left.emplace_back(l.x(), l.y());
      uv_right.emplace_back(r.x(), r.y());
    }
  }
  std::vector<cv::Point2d> n_left, n_right;
  cv::undistortPoints(
      uv_left, n_left, cv::Mat(calib.K1), calib.D1, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  cv::undistortPoints(
      uv_right, n_right, cv::Mat(calib.K2), calib.D2, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  cv::Matx34d P1 = cv::Matx34d::eye(), P2;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) P2(i, j) = calib.R(i, j);
    P2(i, 3) = calib.T[i];
  }
  cv::Mat X;
  cv::triangulatePoints(P1, P2, n_left, n_right, X);
  X.convertTo(X, CV_64F);
  double worst = 0, mean_range = 0;
  for (size_t i = 0; i < truth_in_left.size(); ++i) {
    const Eigen::Vector3d p(X.at<double>(0, i) / X.at<double>(3, i),
                            X.at<double>(1, i) / X.at<double>(3, i),
                            X.at<double>(2, i) / X.at<double>(3, i));
    worst = std::max(worst, (p - truth_in_left[i]).norm());
    mean_range += truth_in_left[i].norm() / truth_in_left.size();
  }
  EXPECT_GT(mean_range, 1.5);
  EXPECT_LT(mean_range, 2.6);
  EXPECT_LT(worst, 1e-3) << "metres";
}

TEST(CameraTest, TrajectoryLooksDownAndMovesAlongX) {
  SynthOptions options;
  const Trajectory trajectory(options, 2);
  const Eigen::Isometry3d a = trajectory.WorldFromLeft(0.0), b = trajectory.WorldFromLeft(10.0);
  EXPECT_LT((a.linear() * Eigen::Vector3d::UnitZ()).z(), -0.8);      // optical axis roughly down
  EXPECT_NEAR(b.translation().x() - a.translation().x(), 4.0, 1.0);  // 0.4 m/s for 10 s
  EXPECT_NEAR(a.translation().z(), 2.0, 0.3);
  // Smooth: poses 1 ms apart differ by under a millimetre.
  const Eigen::Isometry3d c = trajectory.WorldFromLeft(0.001);
  EXPECT_LT((c.translation() - a.translation()).norm(), 1e-3);
}

}  // namespace
}  // namespace reefmesh::synth
