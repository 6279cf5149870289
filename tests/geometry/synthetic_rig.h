#pragma once
// A synthetic stereo rig with exact ground truth: known intrinsics, lens distortion and
// right_from_left pose, and 3D points projected into both views.

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "geometry/stereo_rig.h"
#include "io/calibration.h"

namespace reefmesh::testing {

// A smooth random texture f(x, y): a sum of sinusoids, so a shifted or warped copy is exact.
inline double SinusoidTexture(double x, double y) {
  return 128 + 40 * std::sin(0.31 * x + 0.17 * y) + 30 * std::sin(0.83 * x - 0.29 * y + 1.0) +
         25 * std::sin(0.13 * x + 0.61 * y + 2.0) + 20 * std::sin(0.71 * x + 0.41 * y + 0.5);
}

// 1280x720 pair, 12 cm baseline, slightly rotated, different intrinsics and distortion per view.
inline StereoCalibration SyntheticCalibration() {
  StereoCalibration c;
  c.image_width = 1280;
  c.image_height = 720;
  c.K1 = cv::Matx33d(800, 0, 640.5, 0, 805, 359.5, 0, 0, 1);
  c.D1 = {-0.21, 0.06, 0.0008, -0.0005, -0.01};
  c.K2 = cv::Matx33d(790, 0, 630.2, 0, 792, 364.8, 0, 0, 1);
  c.D2 = {-0.18, 0.045, -0.0006, 0.0007, -0.008};
  cv::Matx33d R;
  cv::Rodrigues(cv::Vec3d(0.01, -0.02, 0.004), R);
  c.R = R;
  c.T = cv::Vec3d(-0.12, 0.003, 0.002);
  return c;
}

// Ground-truth points (left frame) and their exact projections into both original images.
struct SyntheticScene {
  std::vector<cv::Vec3d> points_in_left;
  std::vector<cv::Point2d> left_px;
  std::vector<cv::Point2d> right_px;
};

inline bool InImage(const cv::Point2d& p, const StereoCalibration& c, double margin) {
  return p.x >= margin && p.y >= margin && p.x <= c.image_width - 1 - margin &&
         p.y <= c.image_height - 1 - margin;
}

// Random points at depths [min_depth_m, max_depth_m] seen by both cameras.
inline SyntheticScene RandomScene(const StereoRig& rig, int count, double min_depth_m,
                                  double max_depth_m, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.45, 0.45), z(min_depth_m, max_depth_m);
  const StereoCalibration& c = rig.calibration();
  SyntheticScene s;
  while (static_cast<int>(s.points_in_left.size()) < count) {
    const double depth = z(rng);
    const cv::Vec3d X(u(rng) * 1.4 * depth, u(rng) * 0.8 * depth, depth);
    const cv::Point2d l = rig.ProjectLeft({X})[0];
    const cv::Point2d r = rig.ProjectRight({X})[0];
    if (!InImage(l, c, 20) || !InImage(r, c, 20)) continue;
    s.points_in_left.push_back(X);
    s.left_px.push_back(l);
    s.right_px.push_back(r);
  }
  return s;
}

inline void AddNoise(std::vector<cv::Point2d>& px, double sigma_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, sigma_px);
  for (auto& p : px) p += cv::Point2d(n(rng), n(rng));
}

}  // namespace reefmesh::testing
