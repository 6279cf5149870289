#include "eval/eval.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "eval_command.h"
#include "synthetic_dive.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;
using testing::SyntheticDive;

// Sample step of the reconstruction vertices: off the grid lines, well under the 5 cm radius.
constexpr double kSampleStepM = 0.007;

class EvalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dive_ =
        testing::MakeSyntheticDive(::testing::UnitTest::GetInstance()->current_test_info()->name());
    args_.gt_dir = dive_.dir.string();
    args_.mesh_path = (dive_.dir / "recon.ply").string();
    args_.out_path = (dive_.dir / "eval.json").string();
  }
  void TearDown() override { fs::remove_all(dive_.dir); }

  // The reconstruction frame: the left camera of frame 0.
  static Eigen::Isometry3d ReconFromWorld() { return testing::TrueWorldFromLeft(0).inverse(); }

  // Writes the true trajectory in the reconstruction frame, each position moved by
  // `end_offset_recon * i / (n - 1)` and scaled by `scale`.
  void WriteTrajectory(const Eigen::Vector3d& end_offset_recon, double scale, bool tum_timestamps) {
    std::ofstream out(dive_.dir / "traj.txt");
    out.precision(17);
    out << "# test trajectory\n";
    for (int i = 0; i < testing::kFrames; ++i) {
      const Eigen::Isometry3d T = ReconFromWorld() * testing::TrueWorldFromLeft(i);
      const Eigen::Vector3d t =
          scale * T.translation() + end_offset_recon * i / (testing::kFrames - 1);
      const Eigen::Quaterniond q(T.rotation());
      if (tum_timestamps) {
        out << std::fixed << i / testing::kFps;
      } else {
        out << i << " " << i / testing::kFps;
      }
      out << " " << t.x() << " " << t.y() << " " << t.z() << " " << q.x() << " " << q.y() << " "
          << q.z() << " " << q.w() << "\n";
    }
    args_.trajectory_path = (dive_.dir / "traj.txt").string();
  }

  EvalReport Run(const EvalOptions& options = {}) {
    EvalConfig config;
    config.eval = options;
    return RunEvalCommand(args_, config);
  }

  SyntheticDive dive_;
  EvalCommandArgs args_;
};

TEST_F(EvalTest, TrueSurfaceScoresZeroErrorAndFullCompleteness) {
  testing::WriteReconstruction(args_.mesh_path, testing::SampleSurface(dive_.grid, kSampleStepM, 0),
                               ReconFromWorld());
  const EvalReport r = Run();
  EXPECT_TRUE(r.first_frame_assumed);
  EXPECT_GT(r.accuracy.vertex_count, 20000);
  EXPECT_LT(r.accuracy.median_mm, 0.05);
  EXPECT_LT(r.accuracy.max_mm, 0.2);
  // Only part of the grid is in view: a 0.64 m x 0.48 m footprint swept 0.4 m along x.
  EXPECT_GT(r.completeness.seen_cells, 0);
  EXPECT_LT(r.completeness.seen_cells, r.completeness.total_cells * 3 / 4);
  EXPECT_NEAR(r.completeness.seen_area_m2, 1.04 * 0.48, 0.1);
  EXPECT_EQ(r.completeness.covered_cells, r.completeness.seen_cells);
  EXPECT_DOUBLE_EQ(r.completeness.fraction, 1.0);
  EXPECT_EQ(r.completeness.frames_used, testing::kFrames);

  const nlohmann::json j = nlohmann::json::parse(std::ifstream(args_.out_path));
  EXPECT_DOUBLE_EQ(j["completeness"]["fraction"].get<double>(), 1.0);
  EXPECT_NE(j["frame"]["source"].get<std::string>().find("frame 0"), std::string::npos);
  EXPECT_TRUE(j["trajectory"].is_null());
  EXPECT_EQ(j["options"]["completeness"]["coverage_radius_m"].get<double>(), 0.05);
}

TEST_F(EvalTest, HalfTheSeenSurfaceScoresAboutHalfCompleteness) {
  std::vector<Eigen::Vector3d> half;
  for (const Eigen::Vector3d& p : testing::SampleSurface(dive_.grid, kSampleStepM, 0)) {
    if (p.x() < 0) half.push_back(p);
  }
  testing::WriteReconstruction(args_.mesh_path, half, ReconFromWorld());
  const EvalReport r = Run();
  // x < 0 of the seen strip [-0.52, 0.52], plus the 5 cm coverage band beyond x = 0.
  EXPECT_NEAR(r.completeness.fraction, (0.52 + 0.05) / 1.04, 0.03);
}

TEST_F(EvalTest, SurfaceShiftedFiveMillimetresAlongTheNormalScoresFive) {
  testing::WriteReconstruction(
      args_.mesh_path, testing::SampleSurface(dive_.grid, kSampleStepM, 0.005), ReconFromWorld());
  const EvalReport r = Run();
  EXPECT_NEAR(r.accuracy.median_mm, 5.0, 0.2);
  EXPECT_NEAR(r.accuracy.p90_mm, 5.0, 0.2);  // a vertical distance would read up to 5.4 here
  EXPECT_NEAR(r.accuracy.mean_signed_mm, 5.0, 0.2);
}

TEST_F(EvalTest, TrajectoryWithKnownDriftScoresThatDrift) {
  testing::WriteReconstruction(args_.mesh_path, testing::SampleSurface(dive_.grid, kSampleStepM, 0),
                               ReconFromWorld());
  // 4 mm sideways by the end of 0.4 m: 1 % drift.
  WriteTrajectory({0, 0.004, 0}, 1.0, /*tum_timestamps=*/false);
  const EvalReport r = Run();
  ASSERT_TRUE(r.trajectory);
  EXPECT_FALSE(r.first_frame_assumed);
  EXPECT_EQ(r.trajectory->pose_count, testing::kFrames);
  EXPECT_NEAR(r.trajectory->travelled_gt_m, 0.4, 1e-9);
  EXPECT_NEAR(r.trajectory->end_error_mm, 4.0, 1e-6);
  EXPECT_NEAR(r.trajectory->drift_pct, 1.0, 1e-6);
  // RMSE of 4 mm * i / 20 over i = 0..20.
  double sum_sq = 0;
  for (int i = 0; i < testing::kFrames; ++i)
    sum_sq += std::pow(4.0 * i / (testing::kFrames - 1), 2);
  EXPECT_NEAR(r.trajectory->ate_rmse_mm, std::sqrt(sum_sq / testing::kFrames), 1e-6);
  EXPECT_NEAR(r.trajectory->rotation_rmse_deg, 0, 1e-6);
  EXPECT_NEAR(r.trajectory->scale_error_pct, 0, 0.01);
}

TEST_F(EvalTest, TumTimestampsResolveToFrames) {
  testing::WriteReconstruction(args_.mesh_path, testing::SampleSurface(dive_.grid, kSampleStepM, 0),
                               ReconFromWorld());
  WriteTrajectory({0.002, 0, 0}, 1.0, /*tum_timestamps=*/true);
  const EvalReport r = Run();
  ASSERT_TRUE(r.trajectory);
  EXPECT_EQ(r.last_left_frame, testing::kFrames - 1);
  EXPECT_NEAR(r.trajectory->drift_pct, 0.5, 1e-6);
}

TEST_F(EvalTest, ScaledTrajectoryScoresItsScaleError) {
  testing::WriteReconstruction(args_.mesh_path, testing::SampleSurface(dive_.grid, kSampleStepM, 0),
                               ReconFromWorld());
  WriteTrajectory({0, 0, 0}, 1.02, /*tum_timestamps=*/false);
  const EvalReport r = Run();
  ASSERT_TRUE(r.trajectory);
  EXPECT_NEAR(r.trajectory->scale_error_pct, 2.0, 1e-6);
  EXPECT_NEAR(r.trajectory->sim3_scale_error_pct, 2.0, 1e-6);
  EXPECT_NEAR(r.trajectory->sim3_ate_rmse_mm, 0.0, 1e-6);
  EXPECT_NEAR(r.trajectory->drift_pct, 2.0, 1e-6);
}

// A reconstruction in a frame 1 degree and about a centimetre off its first pose.
Eigen::Isometry3d SmallOffset() {
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.linear() = Eigen::AngleAxisd(testing::kPi / 180, Eigen::Vector3d(1, 2, 0.5).normalized())
                        .toRotationMatrix();
  offset.translation() = Eigen::Vector3d(0.01, -0.006, 0.008);
  return offset;
}

TEST_F(EvalTest, IcpRecoversASmallRigidOffset) {
  const Eigen::Isometry3d recon_from_world = SmallOffset() * ReconFromWorld();
  testing::WriteReconstruction(args_.mesh_path, testing::SampleSurface(dive_.grid, kSampleStepM, 0),
                               recon_from_world);
  const EvalReport unaligned = Run();
  EXPECT_GT(unaligned.accuracy.median_mm, 3.0);  // the offset is visible without ICP

  EvalOptions options;
  options.align = EvalAlign::kIcp;
  const EvalReport r = Run(options);
  ASSERT_TRUE(r.icp);
  EXPECT_TRUE(r.icp->converged);
  EXPECT_LT(r.accuracy.median_mm, 0.05);
  const Eigen::Matrix4d expected = recon_from_world.inverse().matrix();
  EXPECT_LT(
      (r.world_from_recon.matrix().topRightCorner<3, 1>() - expected.topRightCorner<3, 1>()).norm(),
      1e-4);
  EXPECT_LT((r.world_from_recon.rotation - expected.topLeftCorner<3, 3>()).norm(), 1e-4);
  EXPECT_DOUBLE_EQ(r.world_from_recon.scale, 1.0);
}

TEST_F(EvalTest, SimilarityIcpRecoversScale) {
  std::vector<Eigen::Vector3d> world = testing::SampleSurface(dive_.grid, kSampleStepM, 0);
  const Eigen::Isometry3d recon_from_world = SmallOffset() * ReconFromWorld();
  // 1 % too small a reconstruction, about the first camera.
  for (Eigen::Vector3d& p : world) {
    p = recon_from_world.inverse() * (0.99 * (recon_from_world * p));
  }
  testing::WriteReconstruction(args_.mesh_path, world, recon_from_world);
  EvalOptions options;
  options.align = EvalAlign::kIcp;
  options.icp.model = IcpModel::kSimilarity;
  const EvalReport r = Run(options);
  ASSERT_TRUE(r.icp);
  EXPECT_NEAR(r.world_from_recon.scale, 1 / 0.99, 1e-4);
  EXPECT_LT(r.accuracy.median_mm, 0.05);
}

TEST_F(EvalTest, MissingInputsAndBadOptionsAreInputErrors) {
  testing::WriteReconstruction(args_.mesh_path, testing::SampleSurface(dive_.grid, 0.05, 0),
                               ReconFromWorld());
  EvalOptions bad;
  bad.completeness.cell_size_m = 0;
  try {
    Run(bad);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("completeness.cell_size_m = 0"), std::string::npos)
        << e.what();
  }
  std::ofstream(dive_.dir / "traj.txt") << "99 3.3 0 0 0 0 0 0 1\n";
  args_.trajectory_path = (dive_.dir / "traj.txt").string();
  EXPECT_THROW(Run(), InputError);  // frame 99 has no true pose
  args_.trajectory_path.clear();
  fs::remove(dive_.dir / "gt_poses.csv");
  EXPECT_THROW(Run(), InputError);
}

}  // namespace
}  // namespace reefmesh
