#pragma once
// True depth at left-image positions, for scoring reconstructed points (reefmesh study).
//
// Depth is z in the LEFT camera frame (OpenCV axes), metres. Three sources:
// - a disparity map of the left image (Middlebury), with depth = f * b / (d + doffs), f the
//   left focal length, b the baseline and doffs = cx2 - cx1 from the calibration;
// - a depth map of the left image, metres;
// - a synthetic dive: the left pixel's ray, from the true left pose at that frame, cast onto the
//   dive's bilinear height grid (the surface the renderer drew).

#include <array>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "io/calibration.h"
#include "io/dive_gt.h"
#include "util/enum.h"

namespace reefmesh {

enum class GroundTruthKind { kNone, kDisparity, kDepth, kSynthetic };
constexpr std::array<EnumName<GroundTruthKind>, 4> kGroundTruthKindNames{{
    {GroundTruthKind::kNone, "none"},
    {GroundTruthKind::kDisparity, "disparity"},
    {GroundTruthKind::kDepth, "depth"},
    {GroundTruthKind::kSynthetic, "synthetic"},
}};
constexpr std::span<const EnumName<GroundTruthKind>> EnumNames(GroundTruthKind) {
  return kGroundTruthKindNames;
}

// Reads a left disparity map in pixels as CV_64F, 0 = unknown: PFM as stored (non-finite values
// are unknown), 8/16-bit PNG/PGM divided by `scale` (Middlebury: 0 is unknown). InputError for
// an unreadable file or a multi-channel image.
cv::Mat ReadDisparityMap(const std::string& path, double scale);

// Reads a left depth map as CV_64F metres, 0 = unknown: stored value times `scale`; zero and
// non-finite values are unknown. InputError as above.
cv::Mat ReadDepthMap(const std::string& path, double scale);

// Value of a ground-truth map (CV_64F, 0 = unknown) at a sub-pixel position: bilinear where the
// four neighbours are known and their spread is at most `max_spread` (no depth edge), else the
// nearest pixel; only the nearest pixel when `nearest_only` (whole-pixel maps such as Tsukuba's).
// 0 when unknown or outside.
double InterpolateTruth(const cv::Mat& truth, const cv::Point2d& p, double max_spread,
                        bool nearest_only);

class DepthTruth {
 public:
  // No ground truth: every DepthAt is nullopt.
  DepthTruth() = default;
  // From a left disparity map (pixels, 0 = unknown) and the pair's calibration (rectified pair
  // assumed: the map's disparity is x_left - x_right). A map whose known values are all whole
  // pixels is read at the nearest pixel only.
  static DepthTruth FromDisparity(cv::Mat disparity_px, const StereoCalibration& calibration);
  // From a left depth map (metres, 0 = unknown).
  static DepthTruth FromDepth(cv::Mat depth_m);
  // From a synthetic dive's height grid and the true left camera-to-world pose of the frame.
  static DepthTruth FromSyntheticDive(const HeightGrid& grid, const cv::Matx44d& world_from_left,
                                      const StereoCalibration& calibration);

  bool empty() const { return kind_ == GroundTruthKind::kNone; }
  GroundTruthKind kind() const { return kind_; }
  // True depth, metres, at each left image position (original, distorted pixels); nullopt where
  // unknown (outside the map, unknown value, ray missing the grid).
  std::vector<std::optional<double>> DepthsAt(const std::vector<cv::Point2d>& left_px) const;

 private:
  GroundTruthKind kind_ = GroundTruthKind::kNone;
  cv::Mat map_;  // disparity (px) or depth (m), CV_64F
  bool nearest_only_ = false;
  double focal_baseline_ = 0, doffs_px_ = 0;  // disparity -> depth
  struct Synthetic;
  std::shared_ptr<const Synthetic> synthetic_;
};

// Accuracy of estimated depths against the truth. A point "compared" has a known true depth;
// its error is |z - z_true| / z_true (a point behind the camera is over 100% off, one at infinity
// infinitely; both count as wrong matches).
struct DepthAccuracy {
  int points = 0;               // points with an estimated depth
  int compared = 0;             // of which the true depth is known
  int within_1pct = 0;          // error <= 1%
  int within_5pct = 0;          // error <= 5%
  double median_error_pct = 0;  // median relative error, percent (0 when none compared)
  // Median of the signed relative error (z - z_true) / z_true, percent: a depth bias, which a
  // scale error of the whole map follows (0 when none compared; points at infinity left out).
  double median_signed_error_pct = 0;
  int wrong() const { return compared - within_5pct; }
};
DepthAccuracy ScoreDepths(const std::vector<cv::Point2d>& left_px,
                          const std::vector<double>& depth_m, const DepthTruth& truth);

}  // namespace reefmesh
