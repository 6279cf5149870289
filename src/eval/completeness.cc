#include "eval/completeness.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

#include "util/check.h"

namespace reefmesh {
namespace {

// Buckets vertices in cubes of the query radius, so a query reads 27 buckets.
class VertexHash {
 public:
  VertexHash(const std::vector<Eigen::Vector3d>& points, double radius_m)
      : points_(points), radius_m_(radius_m) {
    for (size_t i = 0; i < points.size(); ++i) buckets_[Key(Cell(points[i]))].push_back(i);
  }

  bool AnyWithin(const Eigen::Vector3d& q) const {
    const Eigen::Vector3i c = Cell(q);
    const double r2 = radius_m_ * radius_m_;
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = buckets_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == buckets_.end()) continue;
          for (size_t i : it->second) {
            if ((points_[i] - q).squaredNorm() <= r2) return true;
          }
        }
      }
    }
    return false;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return (p / radius_m_).array().floor().cast<int>();
  }
  static int64_t Key(const Eigen::Vector3i& c) {
    // 21 bits per axis, wrapping: a collision only costs a few extra distance tests.
    constexpr int64_t kMask = (int64_t{1} << 21) - 1;
    return ((c.x() & kMask) << 42) | ((c.y() & kMask) << 21) | (c.z() & kMask);
  }

  const std::vector<Eigen::Vector3d>& points_;
  double radius_m_;
  std::unordered_map<int64_t, std::vector<size_t>> buckets_;
};

}  // namespace

Status CompletenessOptions::Check() const {
  return FirstError({CheckPositive("cell_size_m", cell_size_m),
                     CheckPositive("coverage_radius_m", coverage_radius_m),
                     CheckAtLeast("occlusion_margin_m", occlusion_margin_m, 0.0),
                     CheckAtLeast("min_depth_m", min_depth_m, 0.0),
                     CheckAtLeast("frame_step", frame_step, 1)});
}

CompletenessStats ScoreCompleteness(const std::vector<Eigen::Vector3d>& vertices_world,
                                    const HeightSurface& surface, const LeftCameraModel& camera,
                                    const std::vector<Eigen::Isometry3d>& world_from_left,
                                    const CompletenessOptions& options) {
  options.Check().WithPrefix("completeness.").ThrowIfInvalid();
  CompletenessStats stats;
  stats.frames_used = static_cast<int>(world_from_left.size());
  std::vector<Eigen::Isometry3d> left_from_world;
  left_from_world.reserve(world_from_left.size());
  for (const Eigen::Isometry3d& T : world_from_left) left_from_world.push_back(T.inverse());

  const VertexHash hash(vertices_world, options.coverage_radius_m);
  const double cell = options.cell_size_m;
  const int nx = static_cast<int>(std::floor((surface.max_x() - surface.min_x()) / cell));
  const int ny = static_cast<int>(std::floor((surface.max_y() - surface.min_y()) / cell));
  stats.total_cells = std::max(nx, 0) * std::max(ny, 0);
  stats.grid_nx = std::max(nx, 0);
  stats.grid_ny = std::max(ny, 0);
  stats.cell_state.assign(stats.total_cells, CellCoverage::kUnseen);
  const size_t n_frames = left_from_world.size();
  size_t last_seeing_frame = 0;
  for (int j = 0; j < ny; ++j) {
    const double y = surface.min_y() + (j + 0.5) * cell;
    for (int i = 0; i < nx; ++i) {
      const double x = surface.min_x() + (i + 0.5) * cell;
      const Eigen::Vector3d centre(x, y, surface.HeightAt(x, y));
      bool seen = false;
      // Neighbouring cells are mostly seen by the same frame: try the last one that saw a cell
      // first.
      for (size_t k = 0; k < n_frames && !seen; ++k) {
        const size_t f = (last_seeing_frame + k) % n_frames;
        if (!camera.Project(left_from_world[f] * centre, options.min_depth_m, nullptr)) continue;
        seen =
            !options.occlusion_test || !surface.SegmentBlocked(world_from_left[f].translation(),
                                                               centre, options.occlusion_margin_m);
        if (seen) last_seeing_frame = f;
      }
      if (!seen) continue;
      ++stats.seen_cells;
      const bool covered = hash.AnyWithin(centre);
      if (covered) ++stats.covered_cells;
      stats.cell_state[static_cast<size_t>(j) * nx + i] =
          covered ? CellCoverage::kCovered : CellCoverage::kMissed;
    }
  }
  const double cell_area = cell * cell;
  stats.seen_area_m2 = stats.seen_cells * cell_area;
  stats.covered_area_m2 = stats.covered_cells * cell_area;
  stats.fraction = stats.seen_cells > 0
                       ? static_cast<double>(stats.covered_cells) / stats.seen_cells
                       : std::numeric_limits<double>::quiet_NaN();
  return stats;
}

}  // namespace reefmesh
