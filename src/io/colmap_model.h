#pragma once
// COLMAP sparse model in COLMAP's text format (cameras.txt, images.txt, points3D.txt), as COLMAP
// 3.8 documents it (https://colmap.github.io/format.html, "Text Format") and writes it: comment
// headers, "# Number of images: N, mean observations per image: M", two lines per image (the
// second, POINTS2D, empty when the image has none), ids written as given.
//
// Pixel convention. COLMAP puts the upper-left image corner at (0, 0), so the centre of the
// upper-left pixel is (0.5, 0.5) (COLMAP doc/database.rst, "Keypoints and Descriptors", and
// doc/tutorial.rst on imported features); OpenCV puts that pixel centre at (0, 0). The structs
// below hold reefmesh's (OpenCV) convention; the writer adds 0.5 to cx, cy and to every 2D point,
// so a model written here projects exactly like the OpenCV calibration it came from.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

namespace reefmesh {

struct ColmapCamera {
  int camera_id = 0;
  // "PINHOLE" (fx fy cx cy), "OPENCV" (fx fy cx cy k1 k2 p1 p2) or "FULL_OPENCV"
  // (fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6).
  std::string model = "OPENCV";
  int width = 0, height = 0;  // pixels
  // In the model's order, cx, cy in the OpenCV pixel convention (the writer adds 0.5).
  std::vector<double> params;
};

struct ColmapImage {
  int image_id = 0;
  // World to camera: point_in_cam = cam_from_world_rotation * point_in_world +
  // cam_from_world_translation (COLMAP's QW QX QY QZ TX TY TZ; any non-zero norm, normalised on
  // writing).
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  int camera_id = 0;
  std::string name;  // image file name relative to the image folder; no whitespace
  // Keypoints in the OpenCV pixel convention (the writer adds 0.5), and for each the id of the
  // 3D point it observes, -1 when none.
  std::vector<Eigen::Vector2d> points2d;
  std::vector<int64_t> point3d_ids;
};

struct ColmapPoint {
  int64_t point3d_id = 0;                         // >= 0
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // world frame
  uint8_t r = 0, g = 0, b = 0;
  double error_px = 0;  // mean reprojection error
  // Observations (image_id, index into that image's points2d); at least one.
  std::vector<std::pair<int, int>> track;
};

// Writes cameras.txt, images.txt and points3D.txt into `dir` (created if missing), each
// atomically. Throws InputError for an inconsistent model, naming the item: duplicate ids, an
// unknown camera model or wrong parameter count, an image whose camera is missing, a 2D point
// referring to a missing 3D point, a track element referring to a missing image or 2D point or to
// a 2D point that does not refer back to that 3D point, a 3D point with an empty track, non-finite
// values, a name with whitespace. Throws ProcessingError when a file cannot be written.
void WriteColmapTextModel(const std::string& dir, const std::vector<ColmapCamera>& cameras,
                          const std::vector<ColmapImage>& images,
                          const std::vector<ColmapPoint>& points);

// COLMAP camera of an OpenCV calibration: K (no skew), dist = k1 k2 p1 p2 [k3 [k4 k5 k6]].
// "OPENCV" when k3..k6 are all zero (or absent), "FULL_OPENCV" otherwise. cx, cy stay in the
// OpenCV convention (see above). Throws InputError for a skewed or non-positive K, a distortion
// vector of another length, or a non-positive size.
ColmapCamera ColmapCameraFromCalibration(int camera_id, const cv::Matx33d& K,
                                         const std::vector<double>& dist, int width, int height);

}  // namespace reefmesh
