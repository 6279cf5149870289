#include "geometry/stereo_rig.h"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {

bool AllFinite(const double* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

void CheckIntrinsics(const char* k_name, const cv::Matx33d& K, const char* d_name,
                     const std::vector<double>& D) {
  if (!AllFinite(K.val, 9) || !(K(0, 0) > 0) || !(K(1, 1) > 0)) {
    throw InputError(std::string("calibration ") + k_name +
                     ": focal lengths must be finite and positive");
  }
  const size_t n = D.size();
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    throw InputError(std::string("calibration ") + d_name + " has " + std::to_string(n) +
                     " coefficients: expected 0, 4, 5, 8, 12 or 14");
  }
  if (!AllFinite(D.data(), static_cast<int>(n))) {
    throw InputError(std::string("calibration ") + d_name + ": coefficients must be finite");
  }
}

}  // namespace

cv::Mat DistortionCoefficients(const std::vector<double>& D) {
  return D.empty() ? cv::Mat() : cv::Mat(D, /*copyData=*/true).reshape(1, 1);
}

void MoveMapRows(const cv::Mat& map_x, const cv::Mat& map_y, const RowOffset& offset, double scale,
                 int margin_px, cv::Mat* moved_x, cv::Mat* moved_y) {
  cv::Mat at_x(map_x.size(), CV_32FC1), at_y(map_x.size(), CV_32FC1);
  for (int v = 0; v < at_x.rows; ++v) {
    float* px = at_x.ptr<float>(v);
    float* py = at_y.ptr<float>(v);
    for (int u = 0; u < at_x.cols; ++u) {
      px[u] = static_cast<float>(u);
      py[u] = static_cast<float>(
          v + scale * offset.Offset((u - margin_px) / scale, (v - margin_px) / scale));
    }
  }
  constexpr float kOutside = -1e6f;
  cv::remap(map_x, *moved_x, at_x, at_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(kOutside));
  cv::remap(map_y, *moved_y, at_x, at_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(kOutside));
}

Status RectificationOptions::Check() const {
  return FirstError({
      CheckRange("alpha", alpha, -1.0, 1.0),
      CheckAtLeast("undistort_max_iterations", undistort_max_iterations, 1),
      CheckPositive("undistort_tolerance_px", undistort_tolerance_px),
      CheckAtLeast("refine_margin_px", refine_margin_px, 0),
      vertical_alignment.Check().WithPrefix("vertical_alignment."),
  });
}

Status VerticalAlignmentOptions::Check() const {
  return FirstError({
      CheckAtLeast("min_matches", min_matches, 3),
      CheckPositive("max_offset_px", max_offset_px),
      CheckAtLeast("min_correction_px", min_correction_px, 0.0),
      CheckPositive("outlier_sigmas", outlier_sigmas),
      CheckAtLeast("refits", refits, 0),
      CheckPositive("min_spread_px", min_spread_px),
      CheckAtLeast("min_offset_to_scatter", min_offset_to_scatter, 0.0),
  });
}

void CheckCalibrationForGeometry(const StereoCalibration& c) {
  if (c.image_width <= 0 || c.image_height <= 0) {
    throw InputError("calibration image size " + std::to_string(c.image_width) + "x" +
                     std::to_string(c.image_height) + ": must be positive");
  }
  CheckIntrinsics("K1", c.K1, "D1", c.D1);
  CheckIntrinsics("K2", c.K2, "D2", c.D2);
  if (!AllFinite(c.R.val, 9) || !AllFinite(c.T.val, 3)) {
    throw InputError("calibration R and T must be finite");
  }
  // Tolerance of a rotation read from a text file with ~7 significant digits.
  constexpr double kRotationTolerance = 1e-6;
  const cv::Matx33d should_be_eye = c.R.t() * c.R;
  if (cv::norm(should_be_eye - cv::Matx33d::eye(), cv::NORM_INF) > kRotationTolerance ||
      std::abs(cv::determinant(c.R) - 1.0) > kRotationTolerance) {
    throw InputError("calibration R is not a rotation (orthonormal with det +1)");
  }
  if (!(c.baseline_m() > 0)) throw InputError("calibration T: baseline must be non-zero");
}

StereoRig::StereoRig(const StereoCalibration& calibration, const RectificationOptions& options)
    : calibration_(calibration), options_(options) {
  options_.Check().WithPrefix("rectification.").ThrowIfInvalid();
  CheckCalibrationForGeometry(calibration_);
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(calibration_.K1, DistortionCoefficients(calibration_.D1), calibration_.K2,
                    DistortionCoefficients(calibration_.D2), image_size(), calibration_.R,
                    calibration_.T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, options_.alpha);
  rect_from_left_ = cv::Matx33d(R1);
  rect_from_right_ = cv::Matx33d(R2);
  p1_ = cv::Matx34d(P1);
  p2_ = cv::Matx34d(P2);
  q_ = cv::Matx44d(Q);
  // stereoRectify puts the baseline on the y axis for a vertical rig; rows would not be epipolar.
  if (p2_(1, 3) != 0.0) {
    throw InputError("calibration T = [" + FormatValue(calibration_.T[0]) + ", " +
                     FormatValue(calibration_.T[1]) + ", " + FormatValue(calibration_.T[2]) +
                     "]: only horizontal (side by side) rigs are supported");
  }
}

std::vector<cv::Point2d> StereoRig::Undistort(const std::vector<cv::Point2d>& px,
                                              const cv::Matx33d& K, const std::vector<double>& D,
                                              const cv::Matx33d& R, const cv::Matx34d* P) const {
  std::vector<cv::Point2d> out;
  if (px.empty()) return out;
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                  options_.undistort_max_iterations,
                                  options_.undistort_tolerance_px);
  cv::Mat p = P ? cv::Mat(*P) : cv::Mat();
  cv::undistortPoints(px, out, K, DistortionCoefficients(D), R, p, criteria);
  return out;
}

std::vector<cv::Point2d> StereoRig::Unrectify(const std::vector<cv::Point2d>& rect_px,
                                              const cv::Matx33d& rect_from_cam,
                                              const cv::Matx34d& P, const cv::Matx33d& K,
                                              const std::vector<double>& D) const {
  std::vector<cv::Point2d> out;
  if (rect_px.empty()) return out;
  // Ray through the rectified pixel, rotated back into the camera's own frame.
  const cv::Matx33d cam_from_rect = rect_from_cam.t();
  std::vector<cv::Point3d> rays;
  rays.reserve(rect_px.size());
  for (const cv::Point2d& p : rect_px) {
    const cv::Vec3d ray_in_rect((p.x - P(0, 2)) / P(0, 0), (p.y - P(1, 2)) / P(1, 1), 1.0);
    const cv::Vec3d ray = cam_from_rect * ray_in_rect;
    rays.emplace_back(ray[0], ray[1], ray[2]);
  }
  cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, DistortionCoefficients(D),
                    out);
  return out;
}

std::vector<cv::Point2d> StereoRig::NormalizeLeft(const std::vector<cv::Point2d>& left_px) const {
  return Undistort(left_px, calibration_.K1, calibration_.D1, cv::Matx33d::eye(), nullptr);
}
std::vector<cv::Point2d> StereoRig::NormalizeRight(const std::vector<cv::Point2d>& right_px) const {
  return Undistort(right_px, calibration_.K2, calibration_.D2, cv::Matx33d::eye(), nullptr);
}
std::vector<cv::Point2d> StereoRig::LeftToRectified(const std::vector<cv::Point2d>& left_px) const {
  return Undistort(left_px, calibration_.K1, calibration_.D1, rect_from_left_, &p1_);
}
std::vector<cv::Point2d> StereoRig::RightToRectified(
    const std::vector<cv::Point2d>& right_px) const {
  return Undistort(right_px, calibration_.K2, calibration_.D2, rect_from_right_, &p2_);
}
std::vector<cv::Point2d> StereoRig::RectifiedToLeft(const std::vector<cv::Point2d>& rect_px) const {
  return Unrectify(rect_px, rect_from_left_, p1_, calibration_.K1, calibration_.D1);
}
std::vector<cv::Point2d> StereoRig::RectifiedToRight(
    const std::vector<cv::Point2d>& rect_px) const {
  return Unrectify(rect_px, rect_from_right_, p2_, calibration_.K2, calibration_.D2);
}

std::vector<cv::Point2d> StereoRig::ProjectLeft(
    const std::vector<cv::Vec3d>& points_in_left) const {
  std::vector<cv::Point2d> out;
  if (points_in_left.empty()) return out;
  cv::projectPoints(points_in_left, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), calibration_.K1,
                    DistortionCoefficients(calibration_.D1), out);
  return out;
}

std::vector<cv::Point2d> StereoRig::ProjectRight(
    const std::vector<cv::Vec3d>& points_in_left) const {
  std::vector<cv::Point2d> out;
  if (points_in_left.empty()) return out;
  cv::Vec3d rvec;
  cv::Rodrigues(calibration_.R, rvec);
  cv::projectPoints(points_in_left, rvec, calibration_.T, calibration_.K2,
                    DistortionCoefficients(calibration_.D2), out);
  return out;
}

std::vector<cv::Point2d> ToPoint2d(const std::vector<cv::Point2f>& points) {
  return std::vector<cv::Point2d>(points.begin(), points.end());
}

}  // namespace reefmesh
