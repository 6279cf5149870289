#include "geometry/propagation.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "geometry/dense_stereo.h"
#include "geometry/point_grid.h"
#include "util/check.h"

namespace reefmesh {
namespace {

// A predicted disparity at a corner and its change per pixel along x and y there.
struct Prediction {
  double disparity_px = 0;
  cv::Vec2d gradient{0, 0};
};

// The least-squares plane d = a + b x + c y through the seeds at `at`, or nullopt when they do
// not span a plane, one lies more than max_residual from it or it is steeper than max_gradient.
std::optional<Prediction> PlanePrediction(const std::vector<cv::Point2d>& points,
                                          const std::vector<double>& disparity,
                                          const std::vector<int>& seeds, const cv::Point2d& at,
                                          double max_residual, double max_gradient) {
  Eigen::MatrixXd a(seeds.size(), 3);
  Eigen::VectorXd b(seeds.size());
  for (size_t k = 0; k < seeds.size(); ++k) {
    const cv::Point2d v = points[seeds[k]] - at;  // centred on the query: a is the prediction
    a.row(k) << 1.0, v.x, v.y;
    b[k] = disparity[seeds[k]];
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < 3) return std::nullopt;  // collinear seeds: the slope across them is unknown
  const Eigen::Vector3d plane = qr.solve(b);
  if (std::abs(plane[1]) > max_gradient || std::abs(plane[2]) > max_gradient) return std::nullopt;
  if (((a * plane - b).array().abs() > max_residual).any()) return std::nullopt;
  return Prediction{plane[0], {plane[1], plane[2]}};
}

// Semi-global disparity of the rectified pair at a reduced resolution, over the seeds' range
// widened by the margin; `scale` is the matching resolution over the pair's.
struct SgbmPrior {
  cv::Mat disparity16;
  int min_disparity = 0;
  double scale = 1.0;
  // Disparity in the pair's pixels at an image position (frame position + origin): the plane
  // through the matched disparities of the window around it (`radius_px` in the pair's pixels),
  // if every one of them is matched and none lies more than max_residual_px (pixels of the
  // matching resolution, where the semi-global matching's noise lives) off the plane. A
  // window over a depth edge or an occlusion fails: a window-based refinement is unreliable there.
  std::optional<Prediction> At(const cv::Point2d& image_pos, int radius_px, double max_residual_px,
                               int margin_px, double margin_max_residual_px) const {
    const int x = static_cast<int>(std::lround(image_pos.x * scale));
    const int y = static_cast<int>(std::lround(image_pos.y * scale));
    const int r = std::max(1, static_cast<int>(std::ceil(radius_px * scale)));
    const int outer = r + margin_px;
    if (x - outer < 0 || y - outer < 0 || x + outer >= disparity16.cols ||
        y + outer >= disparity16.rows)
      return std::nullopt;
    // On a full square grid centred on the point the least-squares plane separates:
    // a = mean, b = sum(u d) / sum(u^2), c = sum(v d) / sum(v^2).
    double sum = 0, sum_u = 0, sum_v = 0, sum_uu = 0;
    for (int v = -r; v <= r; ++v) {
      const int16_t* row = disparity16.ptr<int16_t>(y + v) + x;
      for (int u = -r; u <= r; ++u) {
        if (row[u] < 16 * min_disparity) return std::nullopt;  // OpenCV's invalid is below it
        sum += row[u];
        sum_u += u * row[u];
        sum_v += v * row[u];
        sum_uu += u * u;
      }
    }
    const double n = (2.0 * r + 1) * (2.0 * r + 1);
    const double a = sum / n, b = sum_u / sum_uu, c = sum_v / sum_uu;
    const double max_residual16 = max_residual_px * 16;
    const double margin_residual16 = margin_max_residual_px * 16;
    // The margin around the window may be unmatched (flat texture), but what is matched there
    // must lie near the plane too: a foreground carried onto the background beside it jumps.
    for (int v = -outer; v <= outer; ++v) {
      const int16_t* row = disparity16.ptr<int16_t>(y + v) + x;
      for (int u = -outer; u <= outer; ++u) {
        if (row[u] < 16 * min_disparity) continue;
        const bool inner = std::abs(u) <= r && std::abs(v) <= r;
        if (std::abs(row[u] - (a + b * u + c * v)) > (inner ? max_residual16 : margin_residual16))
          return std::nullopt;
      }
    }
    // The slope is the same in either resolution's pixels.
    return Prediction{a / (16.0 * scale), {b / 16.0, c / 16.0}};
  }
};

// The seeds' 2nd-98th percentile disparities widened by `margin` either way, pixels: the range
// the semi-global prior searches and the uniqueness check scans.
std::pair<double, double> DisparityRange(std::vector<double> seed_disparity_px, double margin) {
  const auto [lo, hi] = DepthQuantiles(seed_disparity_px, 0.02, 0.98);
  return {std::min(lo * (1 - margin), lo * (1 + margin)),
          std::max(hi * (1 - margin), hi * (1 + margin))};
}

SgbmPrior ComputeSgbmPrior(const RectifiedPair& pair, std::pair<double, double> range_px,
                           const PropagationOptions& options) {
  SgbmPrior prior;
  prior.scale = std::min(1.0, static_cast<double>(options.sgbm_max_width_px) / pair.left.cols);
  const double lo_px = range_px.first * prior.scale, hi_px = range_px.second * prior.scale;
  prior.min_disparity = static_cast<int>(std::floor(lo_px));
  const int num = 16 * std::max(1, static_cast<int>(std::ceil((hi_px - prior.min_disparity) / 16)));
  cv::Mat left8, right8;
  for (auto [from, to] : {std::pair{&pair.left, &left8}, std::pair{&pair.right, &right8}}) {
    cv::Mat small;
    cv::resize(*from, small, {}, prior.scale, prior.scale, cv::INTER_AREA);
    small.convertTo(*to, CV_8U);
  }
  prior.disparity16 = PaddedSgbmDisparity16(left8, right8, prior.min_disparity, num, {});
  return prior;
}

}  // namespace

Status PropagationOptions::Check() const {
  return FirstError({
      CheckAtLeast("max_corners", max_corners, 1),
      CheckRange("corner_quality", corner_quality, 1e-6, 1.0),
      CheckPositive("min_distance_px", min_distance_px),
      CheckAtLeast("seed_count", seed_count, 3),
      CheckPositive("max_seed_distance_px", max_seed_distance_px),
      CheckAtLeast("max_seed_residual_px", max_seed_residual_px, 0.0),
      CheckPositive("max_disparity_gradient", max_disparity_gradient),
      CheckAtLeast("search_radius_px", search_radius_px, 1),
      CheckAtLeast("rounds", rounds, 1),
      CheckRange("min_zncc", min_zncc, -1.0, 1.0),
      CheckPositive("max_prediction_error_px", max_prediction_error_px),
      CheckRange("max_left_right_difference_px", max_left_right_difference_px, -1.0,
                 std::numeric_limits<double>::max()),
      CheckRange("sgbm_max_width_px", sgbm_max_width_px, 32, 100000),
      CheckRange("disparity_range_margin", disparity_range_margin, 0.0, 1.0),
      CheckPositive("sgbm_max_prediction_error_px", sgbm_max_prediction_error_px),
      CheckPositive("sgbm_max_plane_residual_px", sgbm_max_plane_residual_px),
      CheckRange("sgbm_edge_margin_px", sgbm_edge_margin_px, 0, 64),
      CheckPositive("sgbm_edge_max_residual_px", sgbm_edge_max_residual_px),
      CheckRange("min_uniqueness_margin", min_uniqueness_margin, -1.0, 2.0),
  });
}

PropagationResult PropagateMatches(const RectifiedPair& pair,
                                   const std::vector<cv::Point2d>& seed_left_rect,
                                   const std::vector<double>& seed_disparity_px,
                                   const PropagationOptions& options,
                                   const SubpixelOptions& subpixel, const cv::Mat& corner_image) {
  options.Check().WithPrefix("propagation.").ThrowIfInvalid();
  if (seed_left_rect.size() != seed_disparity_px.size()) {
    throw InputError("PropagateMatches: " + std::to_string(seed_left_rect.size()) +
                     " seed points and " + std::to_string(seed_disparity_px.size()) +
                     " disparities; need one per seed");
  }
  if (!corner_image.empty() && corner_image.size() != pair.left.size()) {
    throw InputError("PropagateMatches: the corner image is " + std::to_string(corner_image.cols) +
                     "x" + std::to_string(corner_image.rows) + " but the pair is " +
                     std::to_string(pair.left.cols) + "x" + std::to_string(pair.left.rows));
  }
  PropagationResult result;
  if (seed_left_rect.size() < static_cast<size_t>(options.seed_count) || pair.left.empty())
    return result;

  // Seeds and accepted corners in one list, in rectified frame coordinates (corners are found in
  // image coordinates, pair.origin apart): a corner accepted in one round seeds the next.
  std::vector<cv::Point2d> points = seed_left_rect;
  std::vector<double> disparity = seed_disparity_px;
  PointGrid grid(pair.left.size(), pair.origin, options.max_seed_distance_px);
  for (size_t i = 0; i < points.size(); ++i) grid.Add(points[i], static_cast<int>(i));

  std::vector<cv::Point2f> found;
  cv::goodFeaturesToTrack(corner_image.empty() ? pair.left : corner_image, found,
                          options.max_corners, options.corner_quality, options.min_distance_px,
                          pair.left_content);
  const double min_d2 = options.min_distance_px * options.min_distance_px;
  std::vector<cv::Point2d> open;  // corners away from every seed, not yet matched
  for (const cv::Point2f& c : found) {
    const cv::Point2d corner = cv::Point2d(c) - pair.origin;
    bool on_seed = false;
    grid.ForNear(corner, [&](int i) {
      const cv::Point2d v = points[i] - corner;
      on_seed = on_seed || v.dot(v) < min_d2;  // that seed already covers this texture
    });
    if (!on_seed) open.push_back(corner);
  }
  result.corners = static_cast<int>(open.size());

  const RectifiedPair swapped{
      pair.right, pair.left,         pair.origin,     pair.right_invalid_sum, pair.left_invalid_sum,
      {},         pair.right_spline, pair.left_spline};
  SubpixelOptions refine = subpixel;
  refine.search_radius_px = options.search_radius_px;
  refine.min_zncc = options.min_zncc;
  // Refines a predicted corner: the match if it is consistent (and, where asked, unique), else
  // counts why not.
  const std::pair<double, double> range_px =
      DisparityRange(seed_disparity_px, options.disparity_range_margin);
  const auto try_match = [&](const cv::Point2d& corner, const Prediction& p, double max_error,
                             bool check_uniqueness) {
    const cv::Vec2d g = options.shear_windows ? p.gradient : cv::Vec2d(0, 0);
    const SubpixelMatch m = RefineDisparity(pair, corner, p.disparity_px, refine, g);
    bool consistent = m.status == SubpixelStatus::kRefined &&
                      std::abs(m.disparity_px - p.disparity_px) <= max_error;
    if (consistent && options.max_left_right_difference_px >= 0) {
      // The same refinement from the right window back into the left image (the swapped pair
      // has disparity -d; seen from the right image the slope is -g / (1 - g_x)): a match in
      // flat or occluded texture does not come back.
      const cv::Point2d right(corner.x - m.disparity_px, corner.y + m.vertical_offset_px);
      const cv::Vec2d back_g = -g / (1 - g[0]);
      const SubpixelMatch back = RefineDisparity(swapped, right, -m.disparity_px, refine, back_g);
      consistent =
          back.status == SubpixelStatus::kRefined &&
          std::abs(back.disparity_px + m.disparity_px) <= options.max_left_right_difference_px;
    }
    if (!consistent) {
      ++result.rejected[static_cast<size_t>(m.status)];
      return std::optional<PropagatedMatch>();
    }
    if (check_uniqueness && options.min_uniqueness_margin >= 0) {
      // A repeated pattern correlates about as well one period away, and semi-global matching
      // may settle on the wrong period where no seed is near.
      const double elsewhere = BestZnccElsewhere(pair, corner, subpixel.window_radius_px,
                                                 range_px.first, range_px.second, m.disparity_px,
                                                 options.search_radius_px, g, refine.interpolation);
      if (elsewhere > m.zncc - options.min_uniqueness_margin) {
        ++result.not_unique;
        return std::optional<PropagatedMatch>();
      }
    }
    return std::optional<PropagatedMatch>({corner, m.disparity_px, m.vertical_offset_px, m.zncc});
  };
  const double max_d2 = options.max_seed_distance_px * options.max_seed_distance_px;
  std::vector<std::pair<double, int>> near;  // squared distance, seed
  std::vector<int> nearest;
  for (int round = 0; round < options.rounds && !open.empty(); ++round) {
    // A corner is refined once, in the first round that predicts it; the others wait for seeds.
    std::vector<cv::Point2d> still_open;
    const size_t accepted_before = result.matches.size();
    for (const cv::Point2d& corner : open) {
      near.clear();
      grid.ForNear(corner, [&](int i) {
        const cv::Point2d v = points[i] - corner;
        if (v.dot(v) <= max_d2) near.emplace_back(v.dot(v), i);
      });
      std::optional<Prediction> prediction;
      if (near.size() >= static_cast<size_t>(options.seed_count)) {
        std::partial_sort(near.begin(), near.begin() + options.seed_count, near.end());
        nearest.clear();
        for (int k = 0; k < options.seed_count; ++k) nearest.push_back(near[k].second);
        prediction = PlanePrediction(points, disparity, nearest, corner,
                                     options.max_seed_residual_px, options.max_disparity_gradient);
      }
      if (!prediction) {
        still_open.push_back(corner);
        continue;
      }
      ++result.predicted;
      if (const auto m = try_match(corner, *prediction, options.max_prediction_error_px, false))
        result.matches.push_back(*m);
    }
    open.swap(still_open);
    if (result.matches.size() == accepted_before) break;
    // This round's matches seed the next (added after the round, so the order of the corners
    // within a round does not matter).
    for (size_t k = accepted_before; k < result.matches.size(); ++k) {
      const PropagatedMatch& m = result.matches[k];
      grid.Add(m.left_rect, static_cast<int>(points.size()));
      points.push_back(m.left_rect);
      disparity.push_back(m.disparity_px);
    }
  }
  if (options.sgbm_prior && !open.empty()) {
    const SgbmPrior prior = ComputeSgbmPrior(pair, range_px, options);
    for (const cv::Point2d& corner : open) {
      const std::optional<Prediction> d = prior.At(
          corner + pair.origin, subpixel.window_radius_px, options.sgbm_max_plane_residual_px,
          options.sgbm_edge_margin_px, options.sgbm_edge_max_residual_px);
      if (!d) continue;
      ++result.sgbm_predicted;
      if (const auto m = try_match(corner, *d, options.sgbm_max_prediction_error_px, true)) {
        result.matches.push_back(*m);
        ++result.sgbm_matches;
      }
    }
  }
  return result;
}

}  // namespace reefmesh
