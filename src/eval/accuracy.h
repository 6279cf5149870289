#pragma once
// Accuracy: the distance of every reconstruction vertex to the true surface.

#include <Eigen/Core>
#include <vector>

#include "eval/height_surface.h"

namespace reefmesh {

struct AccuracyStats {
  int vertex_count = 0;
  int outside_footprint_count = 0;  // vertices whose (x, y) lies outside the height grid
  // Unsigned point-to-surface distances, mm; NaN when there are no vertices.
  double median_mm = 0, p90_mm = 0, max_mm = 0, mean_mm = 0, rms_mm = 0;
  double mean_signed_mm = 0;  // bias: positive above the surface
};

// Linear-interpolation percentile (numpy's default) of unsorted values, q in [0, 100].
double Percentile(std::vector<double> values, double q);

// Scores vertices given in the world frame.
AccuracyStats ScoreAccuracy(const std::vector<Eigen::Vector3d>& vertices_world,
                            const HeightSurface& surface);

}  // namespace reefmesh
