#pragma once
// Plane smoothing of a pair's refined disparities. Sub-pixel refinement locates each match to a
// few hundredths of a pixel, independently of its neighbours; where the neighbours around a
// point lie on one plane to within that noise (a locally flat patch of floor), the plane through
// them predicts the point's disparity better than its own measurement, and the two are averaged
// by their variances. Where they do not (rough ground, a depth edge, too few neighbours) the
// point keeps its own disparity, so relief is not flattened.

#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

struct PlaneSmoothingOptions {
  // Average the disparities of points on locally flat patches with their neighbours' plane.
  bool enabled = true;
  // Neighbours are the other points within this distance in the rectified left image, pixels.
  double radius_px = 20.0;
  // Fewest neighbours (after dropping outliers) that make a plane.
  int min_neighbours = 8;
  // Neighbours farther from their plane than this many robust standard deviations (1.4826 x
  // the median absolute residual) are dropped and the plane fitted again.
  double outlier_sigmas = 3.0;
  // Largest RMS residual of the kept neighbours about their plane, pixels: rougher is relief
  // (or a depth edge), which the plane would flatten.
  double max_plane_rms_px = 0.05;
  // A point farther from its neighbours' plane than this many of their RMS residuals keeps its
  // disparity: it is on another surface (or wrong), not noise about this one.
  double max_deviation_sigmas = 3.0;
  // The residual scale above is at least this, pixels (a plane through nearly exact neighbours
  // would otherwise refuse every point).
  double min_sigma_px = 0.02;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("radius_px", radius_px);
    v("min_neighbours", min_neighbours);
    v("outlier_sigmas", outlier_sigmas);
    v("max_plane_rms_px", max_plane_rms_px);
    v("max_deviation_sigmas", max_deviation_sigmas);
    v("min_sigma_px", min_sigma_px);
  }
};

// What happened to one point's disparity.
enum class SmoothingStatus {
  kSmoothed,       // averaged with its neighbours' plane
  kFewNeighbours,  // fewer than min_neighbours neighbours (or they are collinear)
  kRough,          // the neighbours' plane residual exceeds max_plane_rms_px
  kOffPlane,       // the point lies off its neighbours' plane
};
constexpr std::array<EnumName<SmoothingStatus>, 4> kSmoothingStatusNames{{
    {SmoothingStatus::kSmoothed, "smoothed"},
    {SmoothingStatus::kFewNeighbours, "few_neighbours"},
    {SmoothingStatus::kRough, "rough"},
    {SmoothingStatus::kOffPlane, "off_plane"},
}};
constexpr std::span<const EnumName<SmoothingStatus>> EnumNames(SmoothingStatus) {
  return kSmoothingStatusNames;
}

struct PlaneSmoothingResult {
  std::vector<double> disparity_px;     // one per input point: smoothed, or the input's
  std::vector<SmoothingStatus> status;  // one per input point
  std::array<int, kSmoothingStatusNames.size()> counts{};  // indexed by SmoothingStatus
  int count(SmoothingStatus s) const { return counts[static_cast<size_t>(s)]; }
};

// Smooths `disparity_px` (one per point of `left_rect`, rectified left pixels; disparity = left
// x minus right x). Every neighbour plane is fitted to the input disparities, so the result does
// not depend on the points' order. InputError for inputs of different lengths or options failing
// Check().
PlaneSmoothingResult SmoothDisparityPlanes(const std::vector<cv::Point2d>& left_rect,
                                           const std::vector<double>& disparity_px,
                                           const PlaneSmoothingOptions& options);

}  // namespace reefmesh
