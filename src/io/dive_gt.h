#pragma once
// Ground truth of a synthetic dive (docs/dive_format.md) and reconstruction trajectories
// (/work/shared/reference/output_conventions.md), for the scorer.
//
// Frames: world is z up, metres; camera axes are OpenCV's (x right, y down, z forward). Poses are
// camera-to-world 4x4 matrices (`world_from_left`: X_world = T * X_left).

#include <opencv2/core/matx.hpp>
#include <optional>
#include <string>
#include <vector>

namespace reefmesh {

// The true surface: a float32 height grid. Cell (r, c) is the world point
// (origin_x_m + c * spacing_m, origin_y_m + r * spacing_m, height_m[r * cols + c]).
struct HeightGrid {
  int rows = 0;
  int cols = 0;
  double origin_x_m = 0;
  double origin_y_m = 0;
  double spacing_m = 0;
  std::vector<float> height_m;  // row-major, rows * cols

  float at(int r, int c) const { return height_m[static_cast<size_t>(r) * cols + c]; }
};

// Reads `height_grid: {file, rows, cols, origin_x_m, origin_y_m, spacing_m}` from a scene.yaml
// (other keys are ignored) and the float32 little-endian file it names, relative to the
// scene.yaml directory. Throws InputError naming the file and key: missing file or key, rows or
// cols < 2, spacing <= 0, a non-finite value, a data file of the wrong size.
HeightGrid ReadHeightGrid(const std::string& scene_yaml_path);

// Writes `grid` as `data_path` (float32 little-endian) and a scene.yaml holding only the
// height_grid mapping that names it (relative to the scene.yaml directory when they share it).
// For tests and tools; the renderer writes its own scene.yaml with every parameter. Atomic;
// InputError for an inconsistent grid, ProcessingError when writing fails.
void WriteHeightGrid(const std::string& scene_yaml_path, const std::string& data_path,
                     const HeightGrid& grid);

// One row of gt_poses.csv.
struct GtPose {
  int left_frame = 0;                                // 0-based left video frame index
  double time_s = 0;                                 // index / fps
  cv::Matx44d world_from_left = cv::Matx44d::eye();  // camera-to-world of the LEFT camera
};

// Reads gt_poses.csv (header `left_frame,time_s,T00,...,T33`). Returns the rows sorted by
// left_frame. Throws InputError naming file and line: bad header, wrong column count, a
// non-number, a duplicate frame, a rotation block that is not a rotation, a bottom row other
// than 0 0 0 1, no rows.
std::vector<GtPose> ReadGtPoses(const std::string& path);

// Writes gt_poses.csv atomically, full double precision.
void WriteGtPoses(const std::string& path, const std::vector<GtPose>& poses);

// One trajectory line: camera-to-world of the left camera, world = the reconstruction frame.
struct TrajectoryPose {
  std::optional<int> left_frame;      // 9-column form, or an integer first column of 8
  std::optional<double> timestamp_s;  // 9-column form, or a decimal first column of 8
  cv::Matx44d recon_from_left = cv::Matx44d::eye();
};

// Reads a trajectory in file order: `left_frame_index timestamp tx ty tz qx qy qz qw` or TUM
// `timestamp tx ty tz qx qy qz qw` (an integer literal first is a left frame index, a decimal
// number a timestamp in seconds), whitespace separated, `#` comments and blank lines skipped.
// Quaternions are normalised. Throws InputError naming file and line: wrong column count, a
// non-number, a negative frame index, a zero or non-finite quaternion, no poses.
std::vector<TrajectoryPose> ReadTrajectory(const std::string& path);

// Writes the 9-column form atomically; every pose needs left_frame and timestamp_s (InputError).
void WriteTrajectory(const std::string& path, const std::vector<TrajectoryPose>& poses);

// Rotation of a unit quaternion (Hamilton, x y z w); the quaternion is normalised first.
cv::Matx33d RotationFromQuaternion(double qx, double qy, double qz, double qw);
// Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix.
cv::Vec4d QuaternionFromRotation(const cv::Matx33d& rotation);

}  // namespace reefmesh
