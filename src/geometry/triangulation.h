#pragma once
// Two-view triangulation of matched original-image pixels into the LEFT camera frame.
//
// Each match is undistorted (D1 / D2), triangulated linearly (DLT on normalized coordinates) and,
// optionally, refined by Gauss-Newton on both reprojection errors. Every point carries a status
// instead of an exception, so one bad match never stops a batch.

#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "geometry/stereo_rig.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// Outcome of one triangulated point. Checked in this order; the first failure wins.
enum class PointStatus {
  kValid,
  kBehindCamera,     // depth <= 0 in the left or the right camera
  kTooFar,           // depth in the left camera above max_depth_m
  kLowParallax,      // angle between the two viewing rays below min_parallax_deg
  kHighReprojError,  // reprojection error above max_reprojection_error_px
};
constexpr int kNumPointStatus = 5;
constexpr std::array<EnumName<PointStatus>, kNumPointStatus> kPointStatusNames{{
    {PointStatus::kValid, "valid"},
    {PointStatus::kBehindCamera, "behind_camera"},
    {PointStatus::kTooFar, "too_far"},
    {PointStatus::kLowParallax, "low_parallax"},
    {PointStatus::kHighReprojError, "high_reproj_error"},
}};
constexpr std::span<const EnumName<PointStatus>> EnumNames(PointStatus) {
  return kPointStatusNames;
}

struct TriangulationOptions {
  // Refine the linear solution by Gauss-Newton on the reprojection errors of both views.
  bool refine = true;
  // Gauss-Newton iteration limit, >= 1.
  int max_iterations = 10;
  // Gauss-Newton stops when a step moves the point by less than this fraction of its depth.
  double relative_step_tolerance = 1e-12;
  // Largest accepted depth (z in the left camera), metres.
  double max_depth_m = 50.0;
  // Smallest accepted angle between the two viewing rays at the point, degrees.
  double min_parallax_deg = 0.1;
  // Largest accepted reprojection error (the worse of the two views), original pixels.
  double max_reprojection_error_px = 2.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("refine", refine);
    v("max_iterations", max_iterations);
    v("relative_step_tolerance", relative_step_tolerance);
    v("max_depth_m", max_depth_m);
    v("min_parallax_deg", min_parallax_deg);
    v("max_reprojection_error_px", max_reprojection_error_px);
  }
};

struct TriangulatedPoint {
  cv::Vec3d point_in_left{0, 0, 0};  // metres, left camera frame
  // Reprojection error in original (distorted) pixels: the larger of the left and right errors.
  double reprojection_error_px = 0.0;
  double parallax_deg = 0.0;  // angle between the two viewing rays at the point
  PointStatus status = PointStatus::kValid;
};

struct TriangulationResult {
  std::vector<TriangulatedPoint> points;      // one per input match, same order
  std::array<int, kNumPointStatus> counts{};  // indexed by PointStatus

  int count(PointStatus s) const { return counts[static_cast<int>(s)]; }
};

// Linear (DLT) triangulation of one match given in normalized undistorted coordinates of each
// camera; right_from_left maps left-frame points into the right frame. Returns the point in the
// left frame; non-finite when the rays are parallel.
cv::Vec3d TriangulateLinear(const cv::Point2d& left_normalized, const cv::Point2d& right_normalized,
                            const cv::Matx33d& R, const cv::Vec3d& T);

// Triangulates matched original-image pixels (same length; throws InputError otherwise, or for
// options that fail Check()).
TriangulationResult Triangulate(const StereoRig& rig, const std::vector<cv::Point2d>& left_px,
                                const std::vector<cv::Point2d>& right_px,
                                const TriangulationOptions& options);
TriangulationResult Triangulate(const StereoRig& rig, const std::vector<cv::Point2f>& left_px,
                                const std::vector<cv::Point2f>& right_px,
                                const TriangulationOptions& options);

}  // namespace reefmesh
