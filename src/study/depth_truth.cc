#include "study/depth_truth.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "geometry/stereo_rig.h"
#include "synth/seafloor.h"
#include "util/status.h"

namespace reefmesh {

struct DepthTruth::Synthetic {
  synth::HeightGrid grid;
  cv::Matx44d world_from_left;
  StereoRig rig;
};

namespace {

// Median (the mean of the middle two for an even count); 0 for none.
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  double median = v[mid];
  if (v.size() % 2 == 0) median = 0.5 * (median + *std::max_element(v.begin(), v.begin() + mid));
  return median;
}

cv::Mat ReadSingleChannel(const std::string& path, const char* what) {
  const cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (raw.empty()) throw InputError(std::string(what) + " " + path + ": cannot read the image");
  if (raw.channels() != 1) {
    throw InputError(std::string(what) + " " + path + ": expected one channel, got " +
                     std::to_string(raw.channels()));
  }
  cv::Mat out;
  raw.convertTo(out, CV_64F);
  return out;
}

// Unknown (non-finite or not positive) values become 0.
void ZeroUnknown(cv::Mat& m) {
  for (int y = 0; y < m.rows; ++y) {
    double* row = m.ptr<double>(y);
    for (int x = 0; x < m.cols; ++x) {
      if (!std::isfinite(row[x]) || row[x] <= 0) row[x] = 0;
    }
  }
}

bool AllWholePixels(const cv::Mat& m) {
  for (int y = 0; y < m.rows; ++y) {
    const double* row = m.ptr<double>(y);
    for (int x = 0; x < m.cols; ++x) {
      if (row[x] > 0 && row[x] != std::floor(row[x])) return false;
    }
  }
  return true;
}

}  // namespace

cv::Mat ReadDisparityMap(const std::string& path, double scale) {
  if (!(scale > 0)) throw InputError("disparity " + path + ": gt_scale must be > 0");
  cv::Mat d = ReadSingleChannel(path, "disparity");
  d /= scale;
  ZeroUnknown(d);
  return d;
}

cv::Mat ReadDepthMap(const std::string& path, double scale) {
  if (!(scale > 0)) throw InputError("depth " + path + ": gt_scale must be > 0");
  cv::Mat d = ReadSingleChannel(path, "depth");
  d *= scale;
  ZeroUnknown(d);
  return d;
}

double InterpolateTruth(const cv::Mat& gt, const cv::Point2d& p, double max_spread,
                        bool nearest_only) {
  const int xn = static_cast<int>(std::lround(p.x)), yn = static_cast<int>(std::lround(p.y));
  if (gt.empty() || xn < 0 || yn < 0 || xn >= gt.cols || yn >= gt.rows) return 0;
  const double nearest = gt.at<double>(yn, xn);
  if (nearest_only || nearest <= 0) return nearest;
  const int x0 = static_cast<int>(std::floor(p.x)), y0 = static_cast<int>(std::floor(p.y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= gt.cols || y0 + 1 >= gt.rows) return nearest;
  const double a = gt.at<double>(y0, x0), b = gt.at<double>(y0, x0 + 1);
  const double c = gt.at<double>(y0 + 1, x0), d = gt.at<double>(y0 + 1, x0 + 1);
  if (std::min({a, b, c, d}) <= 0 || std::max({a, b, c, d}) - std::min({a, b, c, d}) > max_spread) {
    return nearest;
  }
  const double fx = p.x - x0, fy = p.y - y0;
  return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy;
}

DepthTruth DepthTruth::FromDisparity(cv::Mat disparity_px, const StereoCalibration& calibration) {
  DepthTruth t;
  t.kind_ = GroundTruthKind::kDisparity;
  t.nearest_only_ = AllWholePixels(disparity_px);
  t.map_ = std::move(disparity_px);
  t.focal_baseline_ = calibration.K1(0, 0) * calibration.baseline_m();
  t.doffs_px_ = calibration.K2(0, 2) - calibration.K1(0, 2);
  return t;
}

DepthTruth DepthTruth::FromDepth(cv::Mat depth_m) {
  DepthTruth t;
  t.kind_ = GroundTruthKind::kDepth;
  t.map_ = std::move(depth_m);
  return t;
}

DepthTruth DepthTruth::FromSyntheticDive(const HeightGrid& grid, const cv::Matx44d& world_from_left,
                                         const StereoCalibration& calibration) {
  synth::HeightGrid g;
  g.origin_x_m = grid.origin_x_m;
  g.origin_y_m = grid.origin_y_m;
  g.spacing_m = grid.spacing_m;
  g.cols = grid.cols;
  g.rows = grid.rows;
  g.z_m = grid.height_m;
  synth::FinishHeightGrid(g);
  DepthTruth t;
  t.kind_ = GroundTruthKind::kSynthetic;
  t.synthetic_ = std::make_shared<const Synthetic>(
      Synthetic{std::move(g), world_from_left, StereoRig(calibration)});
  return t;
}

std::vector<std::optional<double>> DepthTruth::DepthsAt(
    const std::vector<cv::Point2d>& left_px) const {
  std::vector<std::optional<double>> out(left_px.size());
  if (kind_ == GroundTruthKind::kDisparity || kind_ == GroundTruthKind::kDepth) {
    for (size_t i = 0; i < left_px.size(); ++i) {
      // Neighbours more than a pixel of disparity, or 1% of depth, apart straddle a depth edge:
      // no blending across it.
      const double nearest = InterpolateTruth(map_, left_px[i], 0, true);
      const double spread = kind_ == GroundTruthKind::kDisparity ? 1.0 : 0.01 * nearest;
      const double v = InterpolateTruth(map_, left_px[i], spread, nearest_only_);
      if (v <= 0) continue;
      if (kind_ == GroundTruthKind::kDepth) {
        out[i] = v;
      } else if (v + doffs_px_ > 0) {
        out[i] = focal_baseline_ / (v + doffs_px_);
      }
    }
  } else if (kind_ == GroundTruthKind::kSynthetic && !left_px.empty()) {
    const Synthetic& s = *synthetic_;
    const std::vector<cv::Point2d> normalized = s.rig.NormalizeLeft(left_px);
    const Eigen::Vector3d origin(s.world_from_left(0, 3), s.world_from_left(1, 3),
                                 s.world_from_left(2, 3));
    for (size_t i = 0; i < normalized.size(); ++i) {
      const cv::Vec3d ray_cam(normalized[i].x, normalized[i].y, 1.0);
      Eigen::Vector3d ray_world;
      for (int r = 0; r < 3; ++r) {
        ray_world[r] = s.world_from_left(r, 0) * ray_cam[0] + s.world_from_left(r, 1) * ray_cam[1] +
                       s.world_from_left(r, 2) * ray_cam[2];
      }
      // The ray's camera z is 1, so its parameter at the hit is the depth.
      const std::optional<synth::RayHit> hit = synth::IntersectRay(s.grid, origin, ray_world);
      if (hit && hit->t > 0) out[i] = hit->t;
    }
  }
  return out;
}

DepthAccuracy ScoreDepths(const std::vector<cv::Point2d>& left_px,
                          const std::vector<double>& depth_m, const DepthTruth& truth) {
  if (left_px.size() != depth_m.size())
    throw InputError("ScoreDepths: positions and depths differ in number");
  DepthAccuracy a;
  a.points = static_cast<int>(depth_m.size());
  if (truth.empty()) return a;
  const std::vector<std::optional<double>> gt = truth.DepthsAt(left_px);
  std::vector<double> errors, signed_errors;
  for (size_t i = 0; i < gt.size(); ++i) {
    if (!gt[i]) continue;
    ++a.compared;
    const double z = depth_m[i];
    // A point behind the camera (z <= 0) is more than 100% off, so it counts as wrong while
    // medians stay finite; only a point at infinity has an infinite error.
    const double err =
        std::isfinite(z) ? std::abs(z - *gt[i]) / *gt[i] : std::numeric_limits<double>::infinity();
    errors.push_back(err);
    if (std::isfinite(z)) signed_errors.push_back((z - *gt[i]) / *gt[i]);
    if (err <= 0.01) ++a.within_1pct;
    if (err <= 0.05) ++a.within_5pct;
  }
  a.median_error_pct = 100 * Median(std::move(errors));
  a.median_signed_error_pct = 100 * Median(std::move(signed_errors));
  return a;
}

}  // namespace reefmesh
