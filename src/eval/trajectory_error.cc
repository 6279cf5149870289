#include "eval/trajectory_error.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>

#include "util/status.h"

namespace reefmesh {
namespace {
constexpr double kMmPerM = 1000.0;
constexpr double kPercent = 100.0;
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;
// Umeyama needs three points to fix a rotation.
constexpr int kMinPosesForSim3 = 3;

double PathLength(const std::vector<Eigen::Vector3d>& p) {
  double length = 0;
  for (size_t i = 1; i < p.size(); ++i) length += (p[i] - p[i - 1]).norm();
  return length;
}
}  // namespace

std::vector<int> ResolveLeftFrames(const std::vector<TrajectoryPose>& trajectory,
                                   const std::vector<GtPose>& gt_poses) {
  std::map<int, double> time_of_frame;
  for (const GtPose& g : gt_poses) time_of_frame[g.left_frame] = g.time_s;
  // Frame interval: the median of time steps per frame between consecutive true poses.
  std::vector<double> steps;
  for (size_t i = 1; i < gt_poses.size(); ++i) {
    steps.push_back((gt_poses[i].time_s - gt_poses[i - 1].time_s) /
                    (gt_poses[i].left_frame - gt_poses[i - 1].left_frame));
  }
  std::sort(steps.begin(), steps.end());
  const double tolerance_s =
      steps.empty() ? std::numeric_limits<double>::infinity() : steps[steps.size() / 2] / 2;

  std::vector<int> frames;
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const TrajectoryPose& pose = trajectory[i];
    const std::string which = "trajectory pose " + std::to_string(i + 1);
    if (pose.left_frame) {
      if (!time_of_frame.count(*pose.left_frame)) {
        throw InputError(which + ": left frame " + std::to_string(*pose.left_frame) +
                         " has no ground-truth pose");
      }
      frames.push_back(*pose.left_frame);
      continue;
    }
    const double t = pose.timestamp_s.value_or(std::numeric_limits<double>::quiet_NaN());
    int best = -1;
    double best_dt = std::numeric_limits<double>::infinity();
    for (const GtPose& g : gt_poses) {
      const double dt = std::abs(g.time_s - t);
      if (dt < best_dt) best_dt = dt, best = g.left_frame;
    }
    if (!(best_dt <= tolerance_s)) {
      throw InputError(which + ": timestamp " + std::to_string(t) +
                       " s matches no ground-truth frame time (nearest is " +
                       std::to_string(best_dt) + " s away)");
    }
    frames.push_back(best);
  }
  return frames;
}

TrajectoryStats ScoreTrajectory(const std::vector<Eigen::Isometry3d>& recon_from_left,
                                const std::vector<Eigen::Isometry3d>& world_from_left_gt,
                                const Similarity3& world_from_recon) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  TrajectoryStats stats;
  const size_t n = recon_from_left.size();
  stats.pose_count = static_cast<int>(n);
  if (n == 0 || n != world_from_left_gt.size()) {
    throw InputError("trajectory scoring needs one true pose per estimated pose");
  }
  std::vector<Eigen::Vector3d> est_recon, est_world, gt;
  double sum_sq = 0, sum_rot_sq = 0;
  for (size_t i = 0; i < n; ++i) {
    est_recon.push_back(recon_from_left[i].translation());
    est_world.push_back(world_from_recon * est_recon.back());
    gt.push_back(world_from_left_gt[i].translation());
    const double e = (est_world.back() - gt.back()).norm();
    sum_sq += e * e;
    stats.ate_max_mm = std::max(stats.ate_max_mm, e * kMmPerM);
    const Eigen::Matrix3d r_est = world_from_recon.rotation * recon_from_left[i].rotation();
    const double angle =
        Eigen::AngleAxisd(world_from_left_gt[i].rotation().transpose() * r_est).angle();
    sum_rot_sq += angle * angle;
  }
  stats.ate_rmse_mm = std::sqrt(sum_sq / n) * kMmPerM;
  stats.rotation_rmse_deg = std::sqrt(sum_rot_sq / n) * kDegPerRad;
  stats.end_error_mm = (est_world.back() - gt.back()).norm() * kMmPerM;
  stats.travelled_gt_m = PathLength(gt);
  stats.travelled_est_m = PathLength(est_recon);
  const bool moved = n >= 2 && stats.travelled_gt_m > 0;
  stats.drift_pct = moved ? stats.end_error_mm / kMmPerM / stats.travelled_gt_m * kPercent : nan;
  stats.scale_error_pct =
      moved ? (stats.travelled_est_m / stats.travelled_gt_m - 1) * kPercent : nan;

  stats.sim3_scale_error_pct = nan;
  stats.sim3_ate_rmse_mm = nan;
  if (static_cast<int>(n) >= kMinPosesForSim3 && stats.travelled_gt_m > 0) {
    Eigen::Matrix3Xd src(3, n), dst(3, n);
    for (size_t i = 0; i < n; ++i) src.col(i) = est_recon[i], dst.col(i) = gt[i];
    const Eigen::Matrix4d T = Eigen::umeyama(src, dst, /*with_scaling=*/true);
    const double scale = std::cbrt(T.topLeftCorner<3, 3>().determinant());
    double fit_sq = 0;
    for (size_t i = 0; i < n; ++i) {
      fit_sq += ((T.topLeftCorner<3, 3>() * src.col(i) + T.topRightCorner<3, 1>()) - dst.col(i))
                    .squaredNorm();
    }
    // Umeyama's scale maps est onto GT; the reconstruction's own scale error is its inverse.
    stats.sim3_scale_error_pct = (1 / scale - 1) * kPercent;
    stats.sim3_ate_rmse_mm = std::sqrt(fit_sq / n) * kMmPerM;
  }
  return stats;
}

}  // namespace reefmesh
