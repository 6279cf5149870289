#include "eval/eval.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {
constexpr double kMmPerM = 1000.0;
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

Eigen::Isometry3d ToIsometry(const cv::Matx44d& m) {
  Eigen::Matrix4d e;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) e(r, c) = m(r, c);
  }
  return Eigen::Isometry3d(e);
}
}  // namespace

Status EvalOptions::Check() const {
  return FirstError({surface.Check().WithPrefix("surface."),
                     completeness.Check().WithPrefix("completeness."),
                     icp.Check().WithPrefix("icp.")});
}

EvalReport Evaluate(const HeightGrid& grid, const std::vector<GtPose>& gt_poses,
                    const StereoCalibration& calibration,
                    const std::vector<Eigen::Vector3d>& vertices_recon,
                    const std::vector<TrajectoryPose>* trajectory, const EvalOptions& options) {
  options.Check().ThrowIfInvalid();
  if (gt_poses.empty()) throw InputError("ground truth has no poses");
  std::map<int, Eigen::Isometry3d> world_from_left_gt;
  for (const GtPose& g : gt_poses) world_from_left_gt[g.left_frame] = ToIsometry(g.world_from_left);

  EvalReport report;
  std::vector<int> frames;
  if (trajectory) {
    frames = ResolveLeftFrames(*trajectory, gt_poses);
    report.first_left_frame = frames.front();
    report.last_left_frame = *std::max_element(frames.begin(), frames.end());
    const Eigen::Isometry3d first = ToIsometry(trajectory->front().recon_from_left);
    report.first_pose_offset_mm = first.translation().norm() * kMmPerM;
    report.first_pose_rotation_deg = Eigen::AngleAxisd(first.rotation()).angle() * kDegPerRad;
  } else {
    report.first_frame_assumed = true;
    if (!world_from_left_gt.count(0)) {
      throw InputError(
          "without --trajectory the reconstruction frame is left frame 0, which has "
          "no ground-truth pose");
    }
    report.first_left_frame = 0;
    report.last_left_frame = gt_poses.back().left_frame;
  }
  // Seen frames span the poses; one listed out of order may precede the first.
  const int range_lo = trajectory ? *std::min_element(frames.begin(), frames.end()) : 0;

  const HeightSurface surface(grid, options.surface);
  report.world_from_recon =
      Similarity3::FromRigid(world_from_left_gt.at(report.first_left_frame).matrix());
  if (options.align == EvalAlign::kIcp) {
    report.icp = AlignToSurface(vertices_recon, surface, report.world_from_recon, options.icp);
    report.world_from_recon = report.icp->world_from_recon;
  }

  std::vector<Eigen::Vector3d> vertices_world;
  vertices_world.reserve(vertices_recon.size());
  for (const Eigen::Vector3d& v : vertices_recon)
    vertices_world.push_back(report.world_from_recon * v);
  report.accuracy = ScoreAccuracy(vertices_world, surface);

  std::vector<Eigen::Isometry3d> seeing;
  int k = 0;
  for (const GtPose& g : gt_poses) {
    if (g.left_frame < range_lo || g.left_frame > report.last_left_frame) continue;
    if (k++ % options.completeness.frame_step == 0) seeing.push_back(ToIsometry(g.world_from_left));
  }
  report.completeness = ScoreCompleteness(vertices_world, surface, LeftCameraModel(calibration),
                                          seeing, options.completeness);

  if (trajectory) {
    std::vector<Eigen::Isometry3d> est, gt;
    for (size_t i = 0; i < trajectory->size(); ++i) {
      est.push_back(ToIsometry((*trajectory)[i].recon_from_left));
      gt.push_back(world_from_left_gt.at(frames[i]));
    }
    report.trajectory = ScoreTrajectory(est, gt, report.world_from_recon);
  }
  return report;
}

}  // namespace reefmesh
