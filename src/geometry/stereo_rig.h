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

// Residual vertical misalignment of a rectified pair: a calibration that is a little off (or a
// rig that moved since it was calibrated, or refraction at a flat port that the pinhole model
// misses) leaves true matches a fraction of a pixel off each other's row, and 0.6 px of it halves
// the points the sub-pixel stage keeps (docs/pair.md). It is fitted to the pair's own matches.
struct VerticalAlignmentOptions {
  // Fit the misalignment to the matches and resample the right image to remove it.
  bool enabled = true;
  // Fewer matches than this within max_offset_px of their row: no correction.
  int min_matches = 30;
  // Matches farther than this from their row (rectified pixels) are left out of the fit.
  double max_offset_px = 4.0;
  // Correct only when the fitted offset reaches this (pixels) somewhere among the matches...
  // (Middlebury's 0.13-0.14 px misalignments gained nothing from the correction, docs/pair.md.)
  double min_correction_px = 0.15;
  // ...and this multiple of the keypoint rows' own scatter about the fit (robust standard
  // deviation): on hazy and turbid synthetic pairs with an exact calibration the rows scattered
  // 0.55-0.9 px and their fit wandered up to 1 px (docs/pair.md).
  double min_offset_to_scatter = 1.5;
  // Matches departing from the fit by more than this many robust standard deviations (1.4826 x
  // median absolute deviation) are left out of the next fit.
  double outlier_sigmas = 3.0;
  // Robust refits after the first least-squares fit.
  int refits = 5;
  // A slope along x or y is fitted only when the matches' positions spread at least this far
  // along it (standard deviation, pixels); else the offset is constant along it.
  double min_spread_px = 20;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("min_matches", min_matches);
    v("max_offset_px", max_offset_px);
    v("min_correction_px", min_correction_px);
    v("min_offset_to_scatter", min_offset_to_scatter);
    v("outlier_sigmas", outlier_sigmas);
    v("refits", refits);
    v("min_spread_px", min_spread_px);
  }
};

// Row offset of a rectified right image, in rectified pixels of the frame: the true match of a
// left point lies at right rectified (x, y_left + Offset(x, y_left)); the corrected right image
// is right(x, y + Offset(x, y)).
struct RowOffset {
  double at_origin_px = 0;  // offset at rectified (0, 0)
  double per_x = 0;         // change per rectified pixel along x
  double per_y = 0;         // ... and along y
  double Offset(double x, double y) const { return at_origin_px + per_x * x + per_y * y; }
  bool IsZero() const { return at_origin_px == 0 && per_x == 0 && per_y == 0; }
};

// Rectification maps (CV_32FC1, as cv::initUndistortRectifyMap makes them) sampled at rows moved
// by `offset`, so that remapping with them gives image(x, y + offset(x, y)) in one resampling.
// The maps' pixel (u, v) is the rectified frame's pixel ((u - margin_px) / scale,
// (v - margin_px) / scale) (a padded or downscaled rectification); rows moved past the maps'
// edge map far outside the image.
void MoveMapRows(const cv::Mat& map_x, const cv::Mat& map_y, const RowOffset& offset, double scale,
                 int margin_px, cv::Mat* moved_x, cv::Mat* moved_y);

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
  // Per-pair correction of the rectification's residual vertical misalignment.
  VerticalAlignmentOptions vertical_alignment;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("alpha", alpha);
    v("undistort_max_iterations", undistort_max_iterations);
    v("undistort_tolerance_px", undistort_tolerance_px);
    v("refine_margin_px", refine_margin_px);
    v("vertical_alignment", vertical_alignment);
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
