#pragma once
// Trajectory error of the left camera against the true poses of the same left frames.
//
// Positions are compared in the world frame: p_est = world_from_recon * t(recon_from_left).
//   ATE RMSE     sqrt(mean |p_est - p_gt|^2)
//   drift        |p_est - p_gt| at the last pose / GT path length over the poses, in %
//   scale error  est path length (reconstruction units) / GT path length - 1, in %
//   Sim(3) fit   Umeyama similarity of est onto GT positions: its scale - 1 (%) and the RMSE
//                left after it (the shape error, free of the anchoring).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "eval/similarity.h"
#include "io/dive_gt.h"

namespace reefmesh {

struct TrajectoryStats {
  int pose_count = 0;
  double ate_rmse_mm = 0;
  double ate_max_mm = 0;
  double rotation_rmse_deg = 0;  // angle of R_gt^T R_est
  double end_error_mm = 0;
  double travelled_gt_m = 0;
  double travelled_est_m = 0;       // in reconstruction units (metres if its scale is right)
  double drift_pct = 0;             // NaN with fewer than 2 poses or no motion
  double scale_error_pct = 0;       // NaN with fewer than 2 poses or no motion
  double sim3_scale_error_pct = 0;  // NaN with fewer than 3 poses
  double sim3_ate_rmse_mm = 0;      // NaN with fewer than 3 poses
};

// The left frame of every pose: its own index, else the true frame whose time_s is nearest its
// timestamp. Throws InputError naming the pose when that frame has no true pose, or a timestamp
// is more than half the true frame interval away from every true frame time.
std::vector<int> ResolveLeftFrames(const std::vector<TrajectoryPose>& trajectory,
                                   const std::vector<GtPose>& gt_poses);

// Both vectors in the same order, one entry per pose.
TrajectoryStats ScoreTrajectory(const std::vector<Eigen::Isometry3d>& recon_from_left,
                                const std::vector<Eigen::Isometry3d>& world_from_left_gt,
                                const Similarity3& world_from_recon);

}  // namespace reefmesh
