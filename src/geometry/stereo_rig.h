#pragma once
// A calibrated stereo pair: camera models, point undistortion and rectification.
//
// Conventions: OpenCV camera axes (x right, y down, z forward), metres. The calibration gives
// right_from_left: X_right = R * X_left + T. Pixel coordinates come in three flavours:
//   original   pixels of the recorded (distorted) images, as keypoints are detected;
//   normalized undistorted ideal coordinates (x/z, y/z) in one camera's own frame;
//   rectified  pixels of the rectified images (cv::stereoRectify), where true matches share a row.
// Only horizontal rigs (right camera beside the left one) are supported.

#include <opencv2/core.hpp>
#include <vector>

#include "io/calibration.h"
#include "util/status.h"

namespace reefmesh {

struct RectificationOptions {
  // cv::stereoRectify free scaling: 0 keeps only valid pixels, 1 keeps every source pixel,
  // -1 is OpenCV's default (no scaling).
  double alpha = -1.0;
  // Iteration limit of the iterative point undistortion; OpenCV's default of 5 is too few for
  // strong lens distortion.
  int undistort_max_iterations = 100;
  // Stop the undistortion iterations when the reprojected point is this close (pixels).
  double undistort_tolerance_px = 1e-10;
  // The rectified images of the sub-pixel stage extend this far beyond the rectified frame on
  // every side, pixels: a match near the frame's edge (its right point often lies outside it at
  // large disparities) keeps its windows instead of being dropped. 0 by default: 64 gave the
  // real FLSea pair 30 % more points but the turbid dive's map drifted 5.4 % (docs/pair.md).
  int refine_margin_px = 0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("alpha", alpha);
    v("undistort_max_iterations", undistort_max_iterations);
    v("undistort_tolerance_px", undistort_tolerance_px);
    v("refine_margin_px", refine_margin_px);
  }
};

// Throws InputError unless the calibration is usable: positive image size and focal lengths,
// finite values, 0/4/5/8/12/14 distortion coefficients, R a rotation, non-zero baseline.
void CheckCalibrationForGeometry(const StereoCalibration& calibration);

class StereoRig {
 public:
  // Throws InputError for an unusable calibration, bad options or a vertical rig.
  explicit StereoRig(const StereoCalibration& calibration,
                     const RectificationOptions& options = {});

  const StereoCalibration& calibration() const { return calibration_; }
  cv::Size image_size() const { return {calibration_.image_width, calibration_.image_height}; }

  // Rectification (cv::stereoRectify with CALIB_ZERO_DISPARITY).
  const cv::Matx33d& rect_from_left() const { return rect_from_left_; }    // R1
  const cv::Matx33d& rect_from_right() const { return rect_from_right_; }  // R2
  const cv::Matx34d& left_projection() const { return p1_; }               // P1
  const cv::Matx34d& right_projection() const { return p2_; }              // P2
  const RectificationOptions& options() const { return options_; }
  const cv::Matx44d& disparity_to_depth() const { return q_; }  // Q
  double rectified_focal_px() const { return p1_(0, 0); }
  double rectified_baseline_m() const { return -p2_(0, 3) / p2_(0, 0); }

  // Original pixels -> normalized undistorted coordinates in that camera's frame.
  std::vector<cv::Point2d> NormalizeLeft(const std::vector<cv::Point2d>& left_px) const;
  std::vector<cv::Point2d> NormalizeRight(const std::vector<cv::Point2d>& right_px) const;

  // Original pixels <-> rectified pixels.
  std::vector<cv::Point2d> LeftToRectified(const std::vector<cv::Point2d>& left_px) const;
  std::vector<cv::Point2d> RightToRectified(const std::vector<cv::Point2d>& right_px) const;
  std::vector<cv::Point2d> RectifiedToLeft(const std::vector<cv::Point2d>& rect_px) const;
  std::vector<cv::Point2d> RectifiedToRight(const std::vector<cv::Point2d>& rect_px) const;

  // A point in the left camera frame expressed in the right camera frame.
  cv::Vec3d RightFromLeft(const cv::Vec3d& point_in_left) const {
    return calibration_.R * point_in_left + calibration_.T;
  }
  // Projection of points in the left camera frame into original (distorted) pixels.
  std::vector<cv::Point2d> ProjectLeft(const std::vector<cv::Vec3d>& points_in_left) const;
  std::vector<cv::Point2d> ProjectRight(const std::vector<cv::Vec3d>& points_in_left) const;

 private:
  std::vector<cv::Point2d> Undistort(const std::vector<cv::Point2d>& px, const cv::Matx33d& K,
                                     const std::vector<double>& D, const cv::Matx33d& R,
                                     const cv::Matx34d* P) const;
  std::vector<cv::Point2d> Unrectify(const std::vector<cv::Point2d>& rect_px,
                                     const cv::Matx33d& rect_from_cam, const cv::Matx34d& P,
                                     const cv::Matx33d& K, const std::vector<double>& D) const;

  StereoCalibration calibration_;
  RectificationOptions options_;
  cv::Matx33d rect_from_left_, rect_from_right_;
  cv::Matx34d p1_, p2_;
  cv::Matx44d q_;
};

// Distortion coefficients as the 1xN matrix OpenCV expects (empty for none).
cv::Mat DistortionCoefficients(const std::vector<double>& D);

std::vector<cv::Point2d> ToPoint2d(const std::vector<cv::Point2f>& points);

}  // namespace reefmesh
