#include "eval/icp.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {
constexpr int kMinMaxPoints = 10;
constexpr double kMmPerM = 1000.0;

struct Pair {
  Eigen::Vector3d world;   // transformed vertex
  Eigen::Vector3d target;  // nearest surface point
  Eigen::Vector3d normal;
  double distance_m;
};
}  // namespace

Status IcpOptions::Check() const {
  return FirstError({CheckAtLeast("max_iterations", max_iterations, 1),
                     CheckPositive("max_correspondence_m", max_correspondence_m),
                     CheckPositive("inlier_fraction", inlier_fraction),
                     CheckRange("inlier_fraction", inlier_fraction, 0.0, 1.0),
                     CheckPositive("convergence_m", convergence_m),
                     CheckAtLeast("max_points", max_points, kMinMaxPoints)});
}

IcpResult AlignToSurface(const std::vector<Eigen::Vector3d>& vertices_recon,
                         const HeightSurface& surface, const Similarity3& initial,
                         const IcpOptions& options) {
  options.Check().WithPrefix("icp.").ThrowIfInvalid();
  const bool with_scale = options.model == IcpModel::kSimilarity;
  const int unknowns = with_scale ? 7 : 6;

  std::vector<Eigen::Vector3d> points;
  const size_t stride =
      std::max<size_t>(1, (vertices_recon.size() + options.max_points - 1) / options.max_points);
  for (size_t i = 0; i < vertices_recon.size(); i += stride) points.push_back(vertices_recon[i]);

  IcpResult result;
  result.world_from_recon = initial;
  std::vector<Pair> pairs;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    result.iterations = iteration;
    pairs.clear();
    for (const Eigen::Vector3d& p : points) {
      const Eigen::Vector3d w = result.world_from_recon * p;
      const SurfacePoint q = surface.Closest(w, options.max_correspondence_m);
      if (q.distance_m <= options.max_correspondence_m) {
        pairs.push_back({w, q.point, q.normal, q.distance_m});
      }
    }
    std::sort(pairs.begin(), pairs.end(),
              [](const Pair& a, const Pair& b) { return a.distance_m < b.distance_m; });
    pairs.resize(static_cast<size_t>(std::ceil(options.inlier_fraction * pairs.size())));
    if (static_cast<int>(pairs.size()) < unknowns) {
      throw InputError("icp: only " + std::to_string(pairs.size()) +
                       " vertices lie within icp.max_correspondence_m = " +
                       std::to_string(options.max_correspondence_m) +
                       " m of the true surface; the reconstruction is too far from it to align");
    }
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const Pair& pr : pairs) centroid += pr.world;
    centroid /= static_cast<double>(pairs.size());

    Eigen::MatrixXd J(pairs.size(), unknowns);
    Eigen::VectorXd r(pairs.size());
    double max_radius = 0;
    for (size_t i = 0; i < pairs.size(); ++i) {
      const Eigen::Vector3d a = pairs[i].world - centroid;
      const Eigen::Vector3d& n = pairs[i].normal;
      max_radius = std::max(max_radius, a.norm());
      J.block<1, 3>(i, 0) = a.cross(n).transpose();
      J.block<1, 3>(i, 3) = n.transpose();
      if (with_scale) J(i, 6) = n.dot(a);
      r(i) = n.dot(pairs[i].world - pairs[i].target);
    }
    const Eigen::VectorXd x = J.completeOrthogonalDecomposition().solve(-r);
    const Eigen::Vector3d omega = x.segment<3>(0), t = x.segment<3>(3);
    const double log_scale = with_scale ? x(6) : 0.0;

    Similarity3 update;
    update.scale = std::exp(log_scale);
    const double angle = omega.norm();
    update.rotation = angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                                : Eigen::Matrix3d::Identity();
    update.translation = centroid + t - update.scale * (update.rotation * centroid);
    result.world_from_recon = update * result.world_from_recon;

    const double moved = t.norm() + (angle + std::abs(update.scale - 1)) * max_radius;
    if (moved < options.convergence_m) {
      result.converged = true;
      break;
    }
  }
  // Residual after the last update.
  double sum_sq = 0;
  int used = 0;
  std::vector<double> d;
  for (const Eigen::Vector3d& p : points) {
    const SurfacePoint q =
        surface.Closest(result.world_from_recon * p, options.max_correspondence_m);
    if (q.distance_m <= options.max_correspondence_m) d.push_back(q.distance_m);
  }
  std::sort(d.begin(), d.end());
  d.resize(static_cast<size_t>(std::ceil(options.inlier_fraction * d.size())));
  for (double v : d) sum_sq += v * v, ++used;
  result.pairs_used = used;
  result.pair_rms_mm = used > 0 ? std::sqrt(sum_sq / used) * kMmPerM : 0;
  return result;
}

}  // namespace reefmesh
