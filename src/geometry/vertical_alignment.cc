#include "geometry/vertical_alignment.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "util/check.h"

namespace reefmesh {
namespace {

struct Sample {
  double x, y, dy;  // right x, left row, right row minus left row
  double weight;    // inverse variance of dy, up to a common factor
};

double Median(std::vector<double> v) {
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

// Least-squares plane dy = a + b (x - cx) + c (y - cy) over `samples[i]` for the kept i, with the
// slopes that `fit_x` / `fit_y` allow; returned about rectified (0, 0).
RowOffset FitPlane(const std::vector<Sample>& samples, const std::vector<char>& keep, bool fit_x,
                   bool fit_y, double cx, double cy) {
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!keep[i]) continue;
    const Eigen::Vector3d a(1.0, fit_x ? samples[i].x - cx : 0.0, fit_y ? samples[i].y - cy : 0.0);
    h += samples[i].weight * a * a.transpose();
    g += samples[i].weight * a * samples[i].dy;
  }
  // A slope left out gets a unit diagonal and no gradient: it stays 0.
  if (!fit_x) h(1, 1) = 1.0;
  if (!fit_y) h(2, 2) = 1.0;
  const Eigen::Vector3d p = h.ldlt().solve(g);
  RowOffset o;
  o.per_x = p[1];
  o.per_y = p[2];
  o.at_origin_px = p[0] - p[1] * cx - p[2] * cy;
  return o;
}

}  // namespace

VerticalAlignment EstimateVerticalAlignment(const std::vector<cv::Point2d>& left_rect,
                                            const std::vector<cv::Point2d>& right_rect,
                                            const std::vector<double>& scale_px,
                                            const VerticalAlignmentOptions& options) {
  options.Check().WithPrefix("vertical_alignment.").ThrowIfInvalid();
  if (left_rect.size() != right_rect.size() ||
      (!scale_px.empty() && scale_px.size() != left_rect.size())) {
    throw InputError("EstimateVerticalAlignment: " + std::to_string(left_rect.size()) +
                     " left points, " + std::to_string(right_rect.size()) + " right points and " +
                     std::to_string(scale_px.size()) + " scales");
  }
  VerticalAlignment out;
  std::vector<Sample> samples;
  for (size_t i = 0; i < left_rect.size(); ++i) {
    const double dy = right_rect[i].y - left_rect[i].y;
    const double scale = scale_px.empty() ? 1.0 : scale_px[i];
    if (std::isfinite(dy) && std::abs(dy) <= options.max_offset_px &&
        std::isfinite(right_rect[i].x) && scale > 0 && std::isfinite(scale))
      samples.push_back({right_rect[i].x, left_rect[i].y, dy, 1.0 / (scale * scale)});
  }
  out.candidates = static_cast<int>(samples.size());
  if (out.candidates < options.min_matches) {
    out.status = VerticalAlignmentStatus::kTooFewMatches;
    return out;
  }
  double cx = 0, cy = 0;
  for (const Sample& s : samples) {
    cx += s.x;
    cy += s.y;
  }
  cx /= static_cast<double>(samples.size());
  cy /= static_cast<double>(samples.size());
  double vx = 0, vy = 0;
  for (const Sample& s : samples) {
    vx += (s.x - cx) * (s.x - cx);
    vy += (s.y - cy) * (s.y - cy);
  }
  const double spread = options.min_spread_px * options.min_spread_px;
  const bool fit_x = vx / static_cast<double>(samples.size()) >= spread;
  const bool fit_y = vy / static_cast<double>(samples.size()) >= spread;

  std::vector<char> keep(samples.size(), 1);
  RowOffset fit = FitPlane(samples, keep, fit_x, fit_y, cx, cy);
  for (int round = 0; round < options.refits; ++round) {
    // Residuals in units of each match's own scale, so that one bound judges all of them.
    std::vector<double> abs_normalized;
    abs_normalized.reserve(samples.size());
    for (const Sample& s : samples)
      abs_normalized.push_back(std::abs(s.dy - fit.Offset(s.x, s.y)) * std::sqrt(s.weight));
    // A noiseless set (synthetic matches) has sigma 0: keep what the fit explains exactly.
    const double bound = options.outlier_sigmas * std::max(1.4826 * Median(abs_normalized), 1e-9);
    int kept = 0;
    for (size_t i = 0; i < samples.size(); ++i) {
      keep[i] = abs_normalized[i] <= bound;
      kept += keep[i];
    }
    if (kept < 3) break;
    fit = FitPlane(samples, keep, fit_x, fit_y, cx, cy);
  }
  std::vector<double> abs_residual;
  abs_residual.reserve(samples.size());
  for (const Sample& s : samples) abs_residual.push_back(std::abs(s.dy - fit.Offset(s.x, s.y)));
  out.row_offset = fit;
  out.residual_px = 1.4826 * Median(abs_residual);
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!keep[i]) continue;
    ++out.inliers;
    out.max_abs_offset_px =
        std::max(out.max_abs_offset_px, std::abs(fit.Offset(samples[i].x, samples[i].y)));
  }
  if (out.inliers < options.min_matches) {
    out.row_offset = {};
    out.max_abs_offset_px = 0;
    out.status = VerticalAlignmentStatus::kTooFewMatches;
    return out;
  }
  if (out.max_abs_offset_px < options.min_correction_px) {
    out.status = VerticalAlignmentStatus::kBelowThreshold;
  } else if (out.max_abs_offset_px < options.min_offset_to_scatter * out.residual_px) {
    out.status = VerticalAlignmentStatus::kScattered;
  } else {
    out.status = VerticalAlignmentStatus::kApplied;
  }
  return out;
}

std::vector<cv::Point2d> AlignRightRectified(const RowOffset& offset,
                                             const std::vector<cv::Point2d>& right_rect) {
  std::vector<cv::Point2d> out;
  out.reserve(right_rect.size());
  for (const cv::Point2d& p : right_rect) {
    // y' = y - offset(x, y'): two fixed-point steps (the offset changes by well under a
    // thousandth of a pixel per pixel of row).
    double y = p.y - offset.Offset(p.x, p.y);
    y = p.y - offset.Offset(p.x, y);
    out.emplace_back(p.x, y);
  }
  return out;
}

}  // namespace reefmesh
