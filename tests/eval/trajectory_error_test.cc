#include "eval/trajectory_error.h"

#include <gtest/gtest.h>

#include <cmath>

#include "util/status.h"

namespace reefmesh {
namespace {

std::vector<GtPose> GtAt30Fps(int n) {
  std::vector<GtPose> poses;
  for (int i = 0; i < n; ++i) poses.push_back({i, i / 30.0, cv::Matx44d::eye()});
  return poses;
}

TrajectoryPose AtTime(double t) {
  TrajectoryPose p;
  p.timestamp_s = t;
  return p;
}

TEST(TrajectoryErrorTest, TimestampsResolveToTheNearestFrameWithinHalfAnInterval) {
  const std::vector<GtPose> gt = GtAt30Fps(10);
  EXPECT_EQ(ResolveLeftFrames({AtTime(0.0), AtTime(0.1), AtTime(4 / 30.0 + 0.01)}, gt),
            (std::vector<int>{0, 3, 4}));
  EXPECT_THROW(ResolveLeftFrames({AtTime(2.0)}, gt), InputError);
  TrajectoryPose indexed;
  indexed.left_frame = 7;
  indexed.timestamp_s = 99.0;  // the index wins
  EXPECT_EQ(ResolveLeftFrames({indexed}, gt), std::vector<int>{7});
  indexed.left_frame = 10;
  EXPECT_THROW(ResolveLeftFrames({indexed}, gt), InputError);
}

TEST(TrajectoryErrorTest, RotationErrorAndAnchoring) {
  // Three poses along x; the estimate is rotated 2 degrees about z at every pose.
  std::vector<Eigen::Isometry3d> est, gt;
  for (int i = 0; i < 3; ++i) {
    Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
    g.translation() = Eigen::Vector3d(0.1 * i, 0, 0);
    gt.push_back(g);
    Eigen::Isometry3d e = g;
    e.linear() = Eigen::AngleAxisd(2 * 3.14159265358979323846 / 180, Eigen::Vector3d::UnitZ())
                     .toRotationMatrix();
    est.push_back(e);
  }
  Similarity3 world_from_recon;
  world_from_recon.translation = Eigen::Vector3d(0, 0.003, 0);  // a 3 mm anchoring offset
  const TrajectoryStats s = ScoreTrajectory(est, gt, world_from_recon);
  EXPECT_NEAR(s.rotation_rmse_deg, 2.0, 1e-9);
  EXPECT_NEAR(s.ate_rmse_mm, 3.0, 1e-9);
  EXPECT_NEAR(s.sim3_ate_rmse_mm, 0.0, 1e-9);  // the fit removes the anchoring
  EXPECT_NEAR(s.drift_pct, 3.0 / 200 * 100, 1e-9);
}

TEST(TrajectoryErrorTest, SinglePoseHasNoDrift) {
  const TrajectoryStats s = ScoreTrajectory({Eigen::Isometry3d::Identity()},
                                            {Eigen::Isometry3d::Identity()}, Similarity3{});
  EXPECT_TRUE(std::isnan(s.drift_pct));
  EXPECT_TRUE(std::isnan(s.sim3_scale_error_pct));
  EXPECT_EQ(s.ate_rmse_mm, 0.0);
}

}  // namespace
}  // namespace reefmesh
