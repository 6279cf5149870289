#include "geometry/plane_smoothing.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "geometry/point_grid.h"
#include "util/check.h"

namespace reefmesh {
namespace {

// 1.4826 x the median absolute deviation is the standard deviation of normal residuals.
constexpr double kMadToSigma = 1.4826;
// Three plane parameters fitted to n points: the plane's value at a point among them has about
// 3 / n of one point's variance, so the inverse-variance average of the plane and the point's
// own measurement is (n * plane + 3 * own) / (n + 3).
constexpr double kPlaneParameters = 3.0;

struct PlaneFit {
  double value = 0;  // the plane at the query point
  double rms = 0;    // RMS residual of the neighbours it was fitted to
  int neighbours = 0;
};

// Least-squares plane through the neighbours (rows of `a`: 1, dx, dy from the query point),
// nullopt when they do not span a plane.
std::optional<Eigen::Vector3d> FitPlane(const Eigen::MatrixXd& a, const Eigen::VectorXd& b) {
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < 3) return std::nullopt;
  return Eigen::Vector3d(qr.solve(b));
}

// The plane through the neighbours of one point, refitted without its outliers; nullopt when
// too few are left or they are collinear.
std::optional<PlaneFit> NeighbourPlane(const std::vector<cv::Point2d>& points,
                                       const std::vector<double>& disparity,
                                       const std::vector<int>& neighbours, const cv::Point2d& at,
                                       const PlaneSmoothingOptions& options) {
  const int n = static_cast<int>(neighbours.size());
  Eigen::MatrixXd a(n, 3);
  Eigen::VectorXd b(n);
  for (int k = 0; k < n; ++k) {
    const cv::Point2d v = points[neighbours[k]] - at;  // centred: the plane's constant is its value
    a.row(k) << 1.0, v.x, v.y;
    b[k] = disparity[neighbours[k]];
  }
  const std::optional<Eigen::Vector3d> first = FitPlane(a, b);
  if (!first) return std::nullopt;
  const Eigen::VectorXd residual = (a * *first - b).cwiseAbs();
  std::vector<double> sorted(residual.data(), residual.data() + n);
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
  const double limit =
      options.outlier_sigmas * std::max(kMadToSigma * sorted[n / 2], options.min_sigma_px);
  std::vector<int> kept;
  for (int k = 0; k < n; ++k) {
    if (residual[k] <= limit) kept.push_back(k);
  }
  if (static_cast<int>(kept.size()) < options.min_neighbours) return std::nullopt;
  Eigen::MatrixXd ak(kept.size(), 3);
  Eigen::VectorXd bk(kept.size());
  for (size_t k = 0; k < kept.size(); ++k) {
    ak.row(k) = a.row(kept[k]);
    bk[k] = b[kept[k]];
  }
  const std::optional<Eigen::Vector3d> plane = FitPlane(ak, bk);
  if (!plane) return std::nullopt;
  const double rms = std::sqrt((ak * *plane - bk).squaredNorm() / static_cast<double>(kept.size()));
  return PlaneFit{(*plane)[0], rms, static_cast<int>(kept.size())};
}

}  // namespace

Status PlaneSmoothingOptions::Check() const {
  return FirstError({
      CheckPositive("radius_px", radius_px),
      CheckAtLeast("min_neighbours", min_neighbours, 3),
      CheckPositive("outlier_sigmas", outlier_sigmas),
      CheckPositive("max_plane_rms_px", max_plane_rms_px),
      CheckPositive("max_deviation_sigmas", max_deviation_sigmas),
      CheckPositive("min_sigma_px", min_sigma_px),
  });
}

PlaneSmoothingResult SmoothDisparityPlanes(const std::vector<cv::Point2d>& left_rect,
                                           const std::vector<double>& disparity_px,
                                           const PlaneSmoothingOptions& options) {
  options.Check().WithPrefix("plane_smoothing.").ThrowIfInvalid();
  if (left_rect.size() != disparity_px.size()) {
    throw InputError("SmoothDisparityPlanes: " + std::to_string(left_rect.size()) + " points but " +
                     std::to_string(disparity_px.size()) + " disparities");
  }
  PlaneSmoothingResult result;
  result.disparity_px = disparity_px;
  result.status.assign(left_rect.size(), SmoothingStatus::kFewNeighbours);
  if (left_rect.empty()) return result;

  // The points' bounding box is the grid's frame (rectified points may lie off the image).
  double min_x = std::numeric_limits<double>::max(), min_y = min_x;
  double max_x = std::numeric_limits<double>::lowest(), max_y = max_x;
  for (const cv::Point2d& p : left_rect) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    min_x = std::min(min_x, p.x), max_x = std::max(max_x, p.x);
    min_y = std::min(min_y, p.y), max_y = std::max(max_y, p.y);
  }
  if (min_x > max_x) return result;  // no finite point
  const cv::Size extent(static_cast<int>(std::ceil(max_x - min_x)) + 1,
                        static_cast<int>(std::ceil(max_y - min_y)) + 1);
  PointGrid grid(extent, cv::Point2d(-min_x, -min_y), options.radius_px);
  for (size_t i = 0; i < left_rect.size(); ++i) {
    if (std::isfinite(disparity_px[i])) grid.Add(left_rect[i], static_cast<int>(i));
  }

  const double radius2 = options.radius_px * options.radius_px;
  std::vector<int> neighbours;
  for (size_t i = 0; i < left_rect.size(); ++i) {
    const cv::Point2d& p = left_rect[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(disparity_px[i])) continue;
    neighbours.clear();
    grid.ForNear(p, [&](int j) {
      const cv::Point2d v = left_rect[j] - p;
      if (j != static_cast<int>(i) && v.dot(v) <= radius2) neighbours.push_back(j);
    });
    SmoothingStatus& status = result.status[i];
    if (static_cast<int>(neighbours.size()) < options.min_neighbours) continue;
    const std::optional<PlaneFit> plane =
        NeighbourPlane(left_rect, disparity_px, neighbours, p, options);
    if (!plane) continue;
    if (plane->rms > options.max_plane_rms_px) {
      status = SmoothingStatus::kRough;
      continue;
    }
    const double own = disparity_px[i];
    if (std::abs(own - plane->value) >
        options.max_deviation_sigmas * std::max(plane->rms, options.min_sigma_px)) {
      status = SmoothingStatus::kOffPlane;
      continue;
    }
    const double n = plane->neighbours;
    result.disparity_px[i] = (n * plane->value + kPlaneParameters * own) / (n + kPlaneParameters);
    status = SmoothingStatus::kSmoothed;
  }
  for (SmoothingStatus s : result.status) ++result.counts[static_cast<size_t>(s)];
  return result;
}

}  // namespace reefmesh
