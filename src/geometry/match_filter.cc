#include "geometry/match_filter.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "geometry/triangulation.h"
#include "util/check.h"

namespace reefmesh {
namespace {

// Minimum number of matches of the 8-point fundamental matrix.
constexpr int kFundamentalMinMatches = 8;

void CheckLengths(const char* what, size_t left, size_t right) {
  if (left != right) {
    throw InputError(std::string(what) + ": " + std::to_string(left) + " left and " +
                     std::to_string(right) + " right points; need one per match");
  }
}

// Drops every still-kept match for which `keep(i)` is false, then records the stage.
template <typename Keep>
void RunStage(MatchStatus stage, GeometricFilterResult& r, Keep keep) {
  int remaining = 0;
  for (size_t i = 0; i < r.status.size(); ++i) {
    if (r.status[i] != MatchStatus::kKept) continue;
    if (keep(i)) {
      ++remaining;
    } else {
      r.status[i] = stage;
    }
  }
  r.stages.push_back({EnumToString(stage), remaining});
}

// Per match: 1 when it is kept and enough of its `count` nearest kept matches (by position)
// obey |d_i - d_j| <= gradient * |p_i - p_j|. Brute-force neighbour search: a pair has a few
// thousand matches at most.
std::vector<uint8_t> NeighbourSupport(const std::vector<cv::Point2d>& position,
                                      const std::vector<double>& disparity,
                                      const std::vector<MatchStatus>& status, int count,
                                      int min_support, double gradient) {
  std::vector<int> kept;
  for (size_t i = 0; i < status.size(); ++i) {
    if (status[i] == MatchStatus::kKept) kept.push_back(static_cast<int>(i));
  }
  std::vector<uint8_t> supported(status.size(), 0);
  std::vector<std::pair<double, int>> by_distance;  // squared distance, match index
  for (int i : kept) {
    by_distance.clear();
    for (int j : kept) {
      if (j == i) continue;
      const cv::Point2d d = position[j] - position[i];
      by_distance.emplace_back(d.dot(d), j);
    }
    const size_t n = std::min<size_t>(count, by_distance.size());
    std::partial_sort(by_distance.begin(), by_distance.begin() + n, by_distance.end());
    int support = 0;
    for (size_t k = 0; k < n; ++k) {
      const auto [distance_sq, j] = by_distance[k];
      if (std::abs(disparity[i] - disparity[j]) <= gradient * std::sqrt(distance_sq)) ++support;
    }
    supported[i] = support >= std::min<int>(min_support, static_cast<int>(n));
  }
  return supported;
}

}  // namespace

double EpipolarDistancePx(const cv::Matx33d& F, const cv::Point2d& left_px,
                          const cv::Point2d& right_px) {
  const cv::Vec3d xl(left_px.x, left_px.y, 1), xr(right_px.x, right_px.y, 1);
  const cv::Vec3d line_right = F * xl, line_left = F.t() * xr;
  const double e = xr.dot(line_right);
  return std::max(std::abs(e) / std::hypot(line_right[0], line_right[1]),
                  std::abs(e) / std::hypot(line_left[0], line_left[1]));
}

Status GeometricFilterOptions::Check() const {
  Status s = FirstError({
      CheckAtLeast("max_epipolar_distance_px", max_epipolar_distance_px, 0.0),
      CheckRange("min_disparity_px", min_disparity_px, 0.0, max_disparity_px),
      CheckPositive("max_disparity_px", max_disparity_px),
      CheckPositive("min_depth_m", min_depth_m),
      CheckRange("max_depth_m", max_depth_m, min_depth_m, std::numeric_limits<double>::max()),
      CheckPositive("max_reprojection_error_px", max_reprojection_error_px),
      CheckPositive("fundamental_threshold_px", fundamental_threshold_px),
      CheckRange("fundamental_confidence", fundamental_confidence, 0.0, 1.0),
      CheckAtLeast("fundamental_max_iterations", fundamental_max_iterations, 1),
      CheckAtLeast("fundamental_refits", fundamental_refits, 0),
      CheckAtLeast("neighbour_count", neighbour_count, 1),
      CheckAtLeast("min_neighbour_support", min_neighbour_support, 1),
      CheckPositive("max_disparity_gradient", max_disparity_gradient),
  });
  if (!s.ok()) return s;
  return subpixel.Check().WithPrefix("subpixel.");
}

int GeometricFilterResult::num_kept() const {
  return static_cast<int>(std::count(status.begin(), status.end(), MatchStatus::kKept));
}

std::vector<int> GeometricFilterResult::kept_indices() const {
  std::vector<int> out;
  for (size_t i = 0; i < status.size(); ++i) {
    if (status[i] == MatchStatus::kKept) out.push_back(static_cast<int>(i));
  }
  return out;
}

GeometricFilterResult FilterMatches(const StereoRig& rig, const std::vector<cv::Point2d>& left_px,
                                    const std::vector<cv::Point2d>& right_px,
                                    const GeometricFilterOptions& options,
                                    const RectifiedPair* rectified) {
  options.Check().WithPrefix("filter.").ThrowIfInvalid();
  CheckLengths("FilterMatches", left_px.size(), right_px.size());
  if (options.subpixel.enabled && rectified == nullptr) {
    throw InputError(
        "FilterMatches: subpixel.enabled = true needs the rectified pair (RectifyPair)");
  }
  GeometricFilterResult r;
  r.left_px = left_px;
  r.right_px = right_px;
  r.status.assign(left_px.size(), MatchStatus::kKept);
  r.stages.push_back({"input", static_cast<int>(left_px.size())});

  const std::vector<cv::Point2d> left_rect = rig.LeftToRectified(left_px);
  const std::vector<cv::Point2d> right_rect = rig.RightToRectified(right_px);
  if (options.use_epipolar) {
    RunStage(MatchStatus::kEpipolar, r, [&](size_t i) {
      return std::abs(left_rect[i].y - right_rect[i].y) <= options.max_epipolar_distance_px;
    });
  }
  if (options.use_disparity_range) {
    RunStage(MatchStatus::kDisparityRange, r, [&](size_t i) {
      const double d = left_rect[i].x - right_rect[i].x;
      return d >= options.min_disparity_px && d <= options.max_disparity_px;
    });
  }

  if (options.use_positive_depth || options.use_depth_range || options.use_reprojection) {
    // The linear solution is enough to screen outliers; Triangulate refines the survivors.
    const StereoCalibration& c = rig.calibration();
    const std::vector<cv::Point2d> left_n = rig.NormalizeLeft(left_px);
    const std::vector<cv::Point2d> right_n = rig.NormalizeRight(right_px);
    std::vector<cv::Vec3d> x(left_px.size());
    for (size_t i = 0; i < x.size(); ++i) x[i] = TriangulateLinear(left_n[i], right_n[i], c.R, c.T);
    if (options.use_positive_depth) {
      RunStage(MatchStatus::kNegativeDepth, r, [&](size_t i) {
        return x[i][2] > 0 && rig.RightFromLeft(x[i])[2] > 0;  // false for NaN
      });
    }
    if (options.use_depth_range) {
      RunStage(MatchStatus::kDepthRange, r, [&](size_t i) {
        return x[i][2] >= options.min_depth_m && x[i][2] <= options.max_depth_m;
      });
    }
    if (options.use_reprojection) {
      const std::vector<cv::Point2d> left_proj = rig.ProjectLeft(x);
      const std::vector<cv::Point2d> right_proj = rig.ProjectRight(x);
      RunStage(MatchStatus::kReprojection, r, [&](size_t i) {
        const double e =
            std::max(cv::norm(left_proj[i] - left_px[i]), cv::norm(right_proj[i] - right_px[i]));
        return e <= options.max_reprojection_error_px;
      });
    }
  }

  if (options.subpixel.enabled) {
    r.subpixel.resize(left_px.size());
    std::vector<int> refined;
    std::vector<cv::Point2d> refined_rect;
    RunStage(MatchStatus::kSubpixel, r, [&](size_t i) {
      r.subpixel[i] = RefineDisparity(*rectified, left_rect[i], left_rect[i].x - right_rect[i].x,
                                      options.subpixel);
      if (r.subpixel[i].status != SubpixelStatus::kRefined) return false;
      refined.push_back(static_cast<int>(i));
      refined_rect.emplace_back(left_rect[i].x - r.subpixel[i].disparity_px,
                                left_rect[i].y + r.subpixel[i].vertical_offset_px);
      return true;
    });
    const std::vector<cv::Point2d> refined_px = rig.RectifiedToRight(refined_rect);
    for (size_t k = 0; k < refined.size(); ++k) r.right_px[refined[k]] = refined_px[k];
  }

  if (options.use_neighbours) {
    std::vector<double> disparity(left_px.size());
    for (size_t i = 0; i < disparity.size(); ++i) {
      disparity[i] = options.subpixel.enabled && r.status[i] == MatchStatus::kKept
                         ? r.subpixel[i].disparity_px
                         : left_rect[i].x - right_rect[i].x;
    }
    const std::vector<uint8_t> supported =
        NeighbourSupport(left_rect, disparity, r.status, options.neighbour_count,
                         options.min_neighbour_support, options.max_disparity_gradient);
    RunStage(MatchStatus::kNeighbours, r, [&](size_t i) { return supported[i] != 0; });
  }
  return r;
}

GeometricFilterResult FilterMatches(const StereoRig& rig, const std::vector<cv::Point2f>& left_px,
                                    const std::vector<cv::Point2f>& right_px,
                                    const GeometricFilterOptions& options,
                                    const RectifiedPair* rectified) {
  return FilterMatches(rig, ToPoint2d(left_px), ToPoint2d(right_px), options, rectified);
}

GeometricFilterResult FilterMatchesUncalibrated(const std::vector<cv::Point2d>& left_px,
                                                const std::vector<cv::Point2d>& right_px,
                                                const GeometricFilterOptions& options) {
  options.Check().WithPrefix("filter.").ThrowIfInvalid();
  CheckLengths("FilterMatchesUncalibrated", left_px.size(), right_px.size());
  GeometricFilterResult r;
  r.left_px = left_px;
  r.right_px = right_px;
  r.status.assign(left_px.size(), MatchStatus::kKept);
  r.stages.push_back({"input", static_cast<int>(left_px.size())});
  cv::Mat mask, F;
  if (static_cast<int>(left_px.size()) >= kFundamentalMinMatches) {
    // findFundamentalMat's first set is x in x_second^T F x_first = 0.
    F = cv::findFundamentalMat(left_px, right_px, cv::FM_RANSAC, options.fundamental_threshold_px,
                               options.fundamental_confidence, options.fundamental_max_iterations,
                               mask);
  }
  // RANSAC may stack several 3x3 solutions; the first is its best.
  bool ok = F.rows >= 3 && F.cols == 3 && !mask.empty();
  std::vector<bool> inlier(left_px.size(), false);
  if (ok) {
    r.fundamental = cv::Matx33d(cv::Mat(F.rowRange(0, 3)));
    for (size_t i = 0; i < inlier.size(); ++i) inlier[i] = mask.at<uchar>(static_cast<int>(i));
  }
  // The RANSAC model comes from a minimal sample; a least-squares 8-point refit on its inliers,
  // then re-classification, keeps the inliers that the minimal model's error pushed out.
  for (int it = 0; ok && it < options.fundamental_refits; ++it) {
    std::vector<cv::Point2d> l, rr;
    for (size_t i = 0; i < inlier.size(); ++i) {
      if (inlier[i]) {
        l.push_back(left_px[i]);
        rr.push_back(right_px[i]);
      }
    }
    if (static_cast<int>(l.size()) < kFundamentalMinMatches) break;
    const cv::Mat refit = cv::findFundamentalMat(l, rr, cv::FM_8POINT);
    if (refit.rows != 3 || refit.cols != 3) break;
    r.fundamental = cv::Matx33d(refit);
    for (size_t i = 0; i < inlier.size(); ++i) {
      inlier[i] = EpipolarDistancePx(r.fundamental, left_px[i], right_px[i]) <=
                  options.fundamental_threshold_px;
    }
  }
  RunStage(MatchStatus::kFundamental, r, [&](size_t i) { return ok && inlier[i]; });
  return r;
}

}  // namespace reefmesh
