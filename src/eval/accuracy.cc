#include "eval/accuracy.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace reefmesh {
namespace {
constexpr double kMmPerM = 1000.0;
constexpr double kMedian = 50.0;
constexpr double kP90 = 90.0;
constexpr double kMax = 100.0;
}  // namespace

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double pos = q / 100.0 * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (pos - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

AccuracyStats ScoreAccuracy(const std::vector<Eigen::Vector3d>& vertices_world,
                            const HeightSurface& surface) {
  AccuracyStats stats;
  stats.vertex_count = static_cast<int>(vertices_world.size());
  std::vector<double> distances_mm;
  distances_mm.reserve(vertices_world.size());
  double sum = 0, sum_sq = 0, sum_signed = 0;
  for (const Eigen::Vector3d& p : vertices_world) {
    if (!surface.Contains(p.x(), p.y())) ++stats.outside_footprint_count;
    const SurfacePoint q = surface.Closest(p);
    const double d_mm = q.distance_m * kMmPerM;
    distances_mm.push_back(d_mm);
    sum += d_mm;
    sum_sq += d_mm * d_mm;
    sum_signed += q.signed_distance_m * kMmPerM;
  }
  const double n = static_cast<double>(distances_mm.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  stats.mean_mm = n > 0 ? sum / n : nan;
  stats.rms_mm = n > 0 ? std::sqrt(sum_sq / n) : nan;
  stats.mean_signed_mm = n > 0 ? sum_signed / n : nan;
  stats.median_mm = Percentile(distances_mm, kMedian);
  stats.p90_mm = Percentile(distances_mm, kP90);
  stats.max_mm = Percentile(distances_mm, kMax);
  return stats;
}

}  // namespace reefmesh
