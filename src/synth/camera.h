#pragma once
// Camera model of the synthetic rig (OpenCV pinhole + k1 k2 p1 p2 k3, pixel centres at integer
// coordinates, camera axes x right, y down, z forward) and the dive trajectory.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <vector>

#include "io/calibration.h"
#include "synth/synth_options.h"

namespace reefmesh::synth {

struct CameraModel {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> dist{};  // k1 k2 p1 p2 k3

  // Normalised undistorted (x, y) -> distorted pixel, as cv::projectPoints.
  Eigen::Vector2d DistortNormalized(const Eigen::Vector2d& xy) const;
  // Point in camera frame (z > 0) -> distorted pixel.
  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_camera) const;
  // Distorted pixel -> normalised undistorted (x, y): Newton iterations to ~1e-12.
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;
};

struct StereoRigModel {
  CameraModel left, right;
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();  // X_r = R X_l + T
};

// Builds the rig from the options (focal length from the horizontal field of view).
StereoRigModel MakeStereoRig(const SynthCameraOptions& options);
// The rig as a calibration file's content (K, D, R, T in the cv::stereoCalibrate convention).
StereoCalibration ToCalibration(const StereoRigModel& rig);

// Per pixel normalised undistorted ray (x, y) of a camera, row-major: rays[2 * (v * w + u)].
// Precomputed once: the inverse distortion is the costly part of a ray.
std::vector<double> PixelRays(const CameraModel& camera);

// A stretch of blurred frames: left frame indices [first, first + count).
struct BlurStretch {
  int first_frame = 0, count = 0;
  double jerk_axis_angle = 0;  // direction of the extra rotation, radians
};

// The rig's motion: world_from_left(t) as smooth sums of sines (wander), a faster small shake,
// and a jerk (an extra rotation rate) inside blurred stretches. t is on the left video's clock.
class Trajectory {
 public:
  Trajectory(const SynthOptions& options, uint64_t seed);
  Eigen::Isometry3d WorldFromLeft(double time_s) const;
  const std::vector<BlurStretch>& blur_stretches() const { return blur_; }
  bool IsBlurred(int left_frame) const;

 private:
  struct Wave {
    double amplitude, frequency_hz, phase;
  };
  static double Sum(const std::vector<Wave>& waves, double t);
  double JerkAngle(double time_s, double* axis_angle) const;

  SynthTrajectoryOptions options_;
  int fps_;
  double jerk_rad_per_s_;
  double forward_tilt_rad_;
  std::vector<Wave> altitude_, lateral_, speed_, yaw_, pitch_, roll_;
  std::array<std::vector<Wave>, 6> shake_;  // rx ry rz tx ty tz
  std::vector<BlurStretch> blur_;
};

}  // namespace reefmesh::synth
