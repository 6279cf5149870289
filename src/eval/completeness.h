#pragma once
// Completeness: the share of the seafloor the left camera saw that the reconstruction covers.
//
// The footprint of the height grid is cut into square cells of `cell_size_m`. A cell is seen
// when its centre on the surface, (x, y, height(x, y)), projects inside the left image of at
// least one of the given frames (in front of the camera; with `occlusion_test`, the line of
// sight does not pass below the surface). A seen cell is covered when a reconstruction vertex
// lies within `coverage_radius_m` (3D distance) of that centre point.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "eval/camera_model.h"
#include "eval/height_surface.h"
#include "util/status.h"

namespace reefmesh {

struct CompletenessOptions {
  // Side of the square surface cells, metres, > 0.
  double cell_size_m = 0.02;
  // A seen cell is covered when a vertex lies this close to its centre point, metres, > 0.
  double coverage_radius_m = 0.05;
  // Drop cells whose line of sight passes below the height grid.
  bool occlusion_test = true;
  // The last stretch of a line of sight, next to the cell, that the occlusion test ignores so
  // the cell's own slope does not hide it, metres, >= 0.
  double occlusion_margin_m = 0.01;
  // A cell centre must lie farther than this in front of the camera, metres, >= 0.
  double min_depth_m = 0.0;
  // Use every frame_step-th left frame of the range (1 = all), >= 1.
  int frame_step = 1;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("cell_size_m", cell_size_m);
    v("coverage_radius_m", coverage_radius_m);
    v("occlusion_test", occlusion_test);
    v("occlusion_margin_m", occlusion_margin_m);
    v("min_depth_m", min_depth_m);
    v("frame_step", frame_step);
  }
};

// State of one footprint cell in CompletenessStats::cell_state.
enum class CellCoverage : uint8_t {
  kUnseen = 0,   // no given frame sees it
  kMissed = 1,   // seen, no vertex near it: a hole
  kCovered = 2,  // seen and covered
};

struct CompletenessStats {
  int total_cells = 0;    // cells in the footprint
  int seen_cells = 0;     // seen by the left camera in the frames used
  int covered_cells = 0;  // seen and covered
  double fraction = 0;    // covered / seen; NaN when nothing was seen
  double seen_area_m2 = 0;
  double covered_area_m2 = 0;
  int frames_used = 0;
  // Per cell, row j (y = min_y + (j + 0.5) cell) major: where the holes are.
  int grid_nx = 0, grid_ny = 0;
  std::vector<CellCoverage> cell_state;
};

// `world_from_left` holds the true left camera poses of the frames to use; every pose given is
// used (Evaluate applies frame_step when it picks them). Vertices in the world frame.
CompletenessStats ScoreCompleteness(const std::vector<Eigen::Vector3d>& vertices_world,
                                    const HeightSurface& surface, const LeftCameraModel& camera,
                                    const std::vector<Eigen::Isometry3d>& world_from_left,
                                    const CompletenessOptions& options);

}  // namespace reefmesh
