#include "eval/camera_model.h"

#include <algorithm>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <vector>

namespace reefmesh {
namespace {
// Iterations and tolerance of cv::undistortPoints for the border: strong lens distortion needs
// far more than OpenCV's default of 5 iterations.
constexpr int kUndistortIterations = 100;
constexpr double kUndistortEpsilon = 1e-12;
}  // namespace

LeftCameraModel::LeftCameraModel(const StereoCalibration& calibration)
    : fx_(calibration.K1(0, 0)),
      fy_(calibration.K1(1, 1)),
      cx_(calibration.K1(0, 2)),
      cy_(calibration.K1(1, 2)),
      skew_(calibration.K1(0, 1)),
      width_(calibration.image_width),
      height_(calibration.image_height) {
  const std::vector<double>& D = calibration.D1;
  double* coeffs[] = {&k1_, &k2_, &p1_, &p2_, &k3_, &k4_, &k5_, &k6_};
  for (size_t i = 0; i < D.size() && i < std::size(coeffs); ++i) *coeffs[i] = D[i];

  // Every border pixel, undistorted: the field of view the image spans.
  std::vector<cv::Point2d> border;
  for (int x = 0; x < width_; ++x) {
    border.emplace_back(x, 0);
    border.emplace_back(x, height_ - 1);
  }
  for (int y = 0; y < height_; ++y) {
    border.emplace_back(0, y);
    border.emplace_back(width_ - 1, y);
  }
  std::vector<cv::Point2d> normalized;
  cv::undistortPoints(border, normalized, cv::Mat(calibration.K1), cv::Mat(D), cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                       kUndistortIterations, kUndistortEpsilon));
  for (const cv::Point2d& n : normalized) max_radius2_ = std::max(max_radius2_, n.dot(n));
}

Eigen::Vector2d LeftCameraModel::Distort(double x, double y) const {
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = (1 + k1_ * r2 + k2_ * r4 + k3_ * r6) / (1 + k4_ * r2 + k5_ * r4 + k6_ * r6);
  const double xd = x * radial + 2 * p1_ * x * y + p2_ * (r2 + 2 * x * x);
  const double yd = y * radial + p1_ * (r2 + 2 * y * y) + 2 * p2_ * x * y;
  return {fx_ * xd + skew_ * yd + cx_, fy_ * yd + cy_};
}

bool LeftCameraModel::Project(const Eigen::Vector3d& p, double min_depth_m,
                              Eigen::Vector2d* pixel) const {
  if (!(p.z() > min_depth_m) || !(p.z() > 0)) return false;
  const double x = p.x() / p.z(), y = p.y() / p.z();
  if (x * x + y * y > max_radius2_) return false;
  const Eigen::Vector2d px = Distort(x, y);
  if (!(px.x() >= 0 && px.x() < width_ && px.y() >= 0 && px.y() < height_)) return false;
  if (pixel) *pixel = px;
  return true;
}

}  // namespace reefmesh
