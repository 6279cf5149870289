#pragma once
// Projection into the recorded (distorted) left image, with the OpenCV distortion model.

#include <Eigen/Core>

#include "io/calibration.h"

namespace reefmesh {

class LeftCameraModel {
 public:
  // Uses K1, D1 and the image size of `calibration`.
  explicit LeftCameraModel(const StereoCalibration& calibration);

  // Projects a point in the left camera frame (OpenCV axes). Returns false when it is not
  // farther than `min_depth_m` in front, when it lies outside the field of view the image
  // border spans (so that strong distortion cannot fold far-off points back into the image), or
  // when its pixel falls outside [0, width) x [0, height).
  bool Project(const Eigen::Vector3d& p_camera, double min_depth_m, Eigen::Vector2d* pixel) const;

  // Largest squared radius x^2 + y^2 (normalized undistorted coordinates) of the image border.
  double max_radius2() const { return max_radius2_; }

 private:
  Eigen::Vector2d Distort(double x, double y) const;

  double fx_, fy_, cx_, cy_, skew_;
  double k1_ = 0, k2_ = 0, p1_ = 0, p2_ = 0, k3_ = 0, k4_ = 0, k5_ = 0, k6_ = 0;
  int width_, height_;
  double max_radius2_ = 0;
};

}  // namespace reefmesh
