#include "geometry/motion_stereo.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/dense_stereo.h"
#include "geometry/stereo_rig.h"
#include "util/check.h"

namespace reefmesh {

Status MotionStereoOptions::Check() const {
  return FirstError({CheckRange("max_width_px", max_width_px, 32, 100000),
                     CheckRange("min_parallax_deg", min_parallax_deg, 0.0, 90.0),
                     CheckRange("depth_margin", depth_margin, 0.0, 0.9),
                     CheckRange("max_disparities", max_disparities, 16, 4096),
                     CheckRange("max_canvas_scale", max_canvas_scale, 1.0, 4.0),
                     CheckRange("edge_disparity_percentile", edge_disparity_percentile, 0.0, 100.0),
                     CheckRange("block_size", block_size, 1, 31),
                     CheckOdd("block_size", block_size),
                     CheckRange("uniqueness_ratio", uniqueness_ratio, 0, 100),
                     CheckAtLeast("speckle_window_px", speckle_window_px, 0),
                     CheckAtLeast("speckle_range_px", speckle_range_px, 0),
                     CheckAtLeast("max_lr_difference_px", max_lr_difference_px, -1),
                     CheckAtLeast("sample_stride_px", sample_stride_px, 1),
                     CheckAtLeast("max_stereo_disagreement", max_stereo_disagreement, 0.0),
                     CheckAtLeast("agreement_cell_px", agreement_cell_px, 1),
                     CheckAtLeast("max_support_disagreement", max_support_disagreement, 0.0),
                     CheckAtLeast("support_count", support_count, 1),
                     CheckAtLeast("fill_cell_px", fill_cell_px, 0),
                     CheckAtLeast("weight", weight, 0.0),
                     CheckAtLeast("partner_search_pairs", partner_search_pairs, 1)});
}

cv::Size MotionStereoSize(cv::Size image_size, const MotionStereoOptions& options) {
  const double s = std::min(1.0, static_cast<double>(options.max_width_px) / image_size.width);
  return {static_cast<int>(std::lround(image_size.width * s)),
          static_cast<int>(std::lround(image_size.height * s))};
}

namespace {

// How the rectified images are turned so that the partner of a reference pixel lies left of it
// (SGBM's convention), and back.
enum class Turn { kNone, kFlip, kTranspose, kClockwise };

cv::Mat Apply(Turn turn, const cv::Mat& in) {
  cv::Mat out;
  switch (turn) {
    case Turn::kNone:
      out = in;
      break;
    case Turn::kFlip:
      cv::flip(in, out, 1);
      break;
    case Turn::kTranspose:
      cv::transpose(in, out);
      break;
    case Turn::kClockwise:
      cv::rotate(in, out, cv::ROTATE_90_CLOCKWISE);
      break;
  }
  return out;
}

// Turned pixel (u, v) of a turned image -> rectified pixel, for a rectified image of `size`.
cv::Point2d Unturn(Turn turn, double u, double v, cv::Size size) {
  switch (turn) {
    case Turn::kNone:
      return {u, v};
    case Turn::kFlip:
      return {size.width - 1 - u, v};
    case Turn::kTranspose:
      return {v, u};
    case Turn::kClockwise:
      return {v, size.height - 1 - u};
  }
  return {u, v};
}

}  // namespace

bool MotionBaselineSuffices(double baseline_m, double min_depth_m, double max_depth_m,
                            const MotionStereoOptions& options) {
  const double mid_depth_m = 0.5 * (min_depth_m + max_depth_m);
  return std::atan2(baseline_m, mid_depth_m) * 180.0 / std::numbers::pi >= options.min_parallax_deg;
}

MotionStereoPoints ComputeMotionStereo(const cv::Mat& ref_gray, const cv::Mat& ref_color,
                                       const cv::Mat& other_gray, const cv::Matx33d& K,
                                       const std::vector<double>& D, cv::Size image_size,
                                       const cv::Matx33d& R, const cv::Vec3d& t, double min_depth_m,
                                       double max_depth_m, const MotionStereoOptions& options) {
  options.Check().WithPrefix("map.motion_stereo.").ThrowIfInvalid();
  const cv::Size size = MotionStereoSize(image_size, options);
  if (ref_gray.size() != size || other_gray.size() != size || ref_color.size() != size ||
      ref_gray.type() != CV_8UC1 || other_gray.type() != CV_8UC1 ||
      (ref_color.type() != CV_8UC1 && ref_color.type() != CV_8UC3)) {
    throw InputError("motion stereo needs 8-bit grey images (colour: grey or BGR) of " +
                     std::to_string(size.width) + "x" + std::to_string(size.height));
  }
  if (!(min_depth_m > 0) || !(max_depth_m > min_depth_m)) {
    throw InputError("motion stereo: bad depth range [" + FormatValue(min_depth_m) + ", " +
                     FormatValue(max_depth_m) + "] m");
  }
  MotionStereoPoints out;
  if (!MotionBaselineSuffices(cv::norm(t), min_depth_m, max_depth_m, options)) {
    out.status = MotionStereoStatus::kShortBaseline;
    return out;
  }
  // The intrinsics at the matching size: pixel centres scale as (u + 0.5) s - 0.5.
  const double sx = static_cast<double>(size.width) / image_size.width;
  const double sy = static_cast<double>(size.height) / image_size.height;
  cv::Matx33d k = K;
  k(0, 0) *= sx;
  k(0, 1) *= sx;
  k(0, 2) = (K(0, 2) + 0.5) * sx - 0.5;
  k(1, 1) *= sy;
  k(1, 2) = (K(1, 2) + 0.5) * sy - 0.5;
  const cv::Mat dist = DistortionCoefficients(D);
  cv::Mat r1, r2, p1, p2, q;
  // alpha = -1 keeps the scale (alpha = 1, every source pixel, can shrink the image to a few
  // pixels where strong lens distortion diverges beyond the corners).
  cv::stereoRectify(cv::Mat(k), dist, cv::Mat(k), dist, size, cv::Mat(R), cv::Mat(t), r1, r2, p1,
                    p2, q, cv::CALIB_ZERO_DISPARITY, -1.0, size);
  // That cuts the corners the rectifying rotation moves out, and the image edges are what motion
  // stereo is for: the canvas is grown to hold the whole reference image, up to
  // max_canvas_scale times each side, and scaled down beyond that.
  std::vector<cv::Point2d> border, rect_border;
  for (int i = 0; i <= 16; ++i) {
    const double x = (size.width - 1) * i / 16.0, y = (size.height - 1) * i / 16.0;
    border.insert(border.end(),
                  {{x, 0.0}, {x, size.height - 1.0}, {0.0, y}, {size.width - 1.0, y}});
  }
  cv::undistortPoints(border, rect_border, cv::Mat(k), dist, r1, p1);
  double x_min = 0, x_max = size.width - 1.0, y_min = 0, y_max = size.height - 1.0;
  for (const cv::Point2d& p : rect_border) {
    x_min = std::min(x_min, p.x);
    x_max = std::max(x_max, p.x);
    y_min = std::min(y_min, p.y);
    y_max = std::max(y_max, p.y);
  }
  const double a = std::min({1.0, options.max_canvas_scale * size.width / (x_max - x_min + 1),
                             options.max_canvas_scale * size.height / (y_max - y_min + 1)});
  const cv::Size canvas(static_cast<int>(std::ceil(a * (x_max - x_min))) + 1,
                        static_cast<int>(std::ceil(a * (y_max - y_min))) + 1);
  for (cv::Mat* p : {&p1, &p2}) {
    p->row(0) = a * p->row(0) - a * x_min * p->row(2);
    p->row(1) = a * p->row(1) - a * y_min * p->row(2);
  }
  // Rectified: a point at depth Z lies at x1 - x2 = -P2(0,3) / Z (horizontal baseline) or
  // y1 - y2 = -P2(1,3) / Z (vertical).
  const bool vertical = std::abs(p2.at<double>(1, 3)) > std::abs(p2.at<double>(0, 3));
  const double shift = p2.at<double>(vertical ? 1 : 0, 3);  // focal px x baseline m
  const Turn turn = vertical ? (shift < 0 ? Turn::kTranspose : Turn::kClockwise)
                             : (shift < 0 ? Turn::kNone : Turn::kFlip);
  const double fb = std::abs(shift);
  const double focal_px = p1.at<double>(0, 0);
  const double cx = p1.at<double>(0, 2), cy = p1.at<double>(1, 2);
  const double d_min = fb / (max_depth_m * (1 + options.depth_margin));
  const double d_max = fb / (min_depth_m * (1 - options.depth_margin));
  const int min_disparity = static_cast<int>(std::floor(d_min));
  const int num_disparities =
      std::max(16, static_cast<int>(std::ceil((d_max - min_disparity) / 16.0)) * 16);
  if (num_disparities > options.max_disparities) {
    out.status = MotionStereoStatus::kTooManyDisparities;
    return out;
  }
  cv::Mat map1x, map1y, map2x, map2y;
  cv::initUndistortRectifyMap(cv::Mat(k), dist, r1, p1, canvas, CV_32FC1, map1x, map1y);
  cv::initUndistortRectifyMap(cv::Mat(k), dist, r2, p2, canvas, CV_32FC1, map2x, map2y);
  const auto rectify = [&](const cv::Mat& image, const cv::Mat& mx, const cv::Mat& my) {
    cv::Mat rect;
    cv::remap(image, rect, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    return Apply(turn, rect);
  };
  // Pixels whose whole matching block lies on image content (SGBM is biased where it does not).
  const auto block_inside = [&](const cv::Mat& mx, const cv::Mat& my) {
    return BlockInsideContent(rectify(cv::Mat(size, CV_8UC1, cv::Scalar(255)), mx, my),
                              options.block_size);
  };
  cv::Mat l = rectify(ref_gray, map1x, map1y), r = rectify(other_gray, map2x, map2y);
  const cv::Mat inside_l = block_inside(map1x, map1y), inside_r = block_inside(map2x, map2y);
  const cv::Size turned = l.size();
  const cv::Mat disparity16 = PaddedSgbmDisparity16(
      l, r, min_disparity, num_disparities,
      {options.block_size, options.uniqueness_ratio, options.speckle_window_px,
       options.speckle_range_px, options.max_lr_difference_px, options.three_way});
  // Reference pixels whose true partner lies before the other image's content in their row (the
  // part of the reference view the other view does not overlap) still get some partner from
  // SGBM, at too small a disparity, i.e. too deep: per row, pixels closer to where the other
  // image's content starts than the edge_disparity_percentile of the row's disparities are
  // dropped (DenseStereo does the same at the stereo image's edge).
  std::vector<int> first_valid(turned.height, turned.width);
  std::vector<int16_t> valid;
  for (int v = 0; v < turned.height; ++v) {
    const int16_t* row = disparity16.ptr<int16_t>(v);
    const uchar* content_r = inside_r.ptr<uchar>(v);
    const int content_start =
        static_cast<int>(std::find(content_r, content_r + turned.width, 255) - content_r);
    valid.clear();
    for (int u = 0; u < turned.width; ++u) {
      if (row[u] > min_disparity * 16) valid.push_back(row[u]);
    }
    if (valid.empty()) continue;
    const int16_t edge_disparity16 =
        RowDisparityPercentile(valid, options.edge_disparity_percentile);
    first_valid[v] = content_start + static_cast<int>(std::ceil(edge_disparity16 / 16.0)) +
                     options.block_size / 2;
  }
  const cv::Matx33d ref_from_rect = cv::Matx33d(r1).t();
  const int16_t top = static_cast<int16_t>((min_disparity + num_disparities - 1) * 16);
  std::vector<cv::Vec3d> points;
  for (int v = 0; v < turned.height; v += options.sample_stride_px) {
    const int16_t* row = disparity16.ptr<int16_t>(v);
    for (int u = first_valid[v]; u < turned.width; u += options.sample_stride_px) {
      // Invalid, or at either end of the search range (the true disparity may lie beyond).
      if (row[u] <= min_disparity * 16 || row[u] >= top || !inside_l.at<uchar>(v, u)) continue;
      const double d = row[u] / 16.0;
      const int partner = static_cast<int>(std::lround(u - d));
      if (partner < 0 || !inside_r.at<uchar>(v, partner)) continue;
      const double z = fb / d;
      if (z < min_depth_m * (1 - options.depth_margin) ||
          z > max_depth_m * (1 + options.depth_margin))
        continue;
      const cv::Point2d rect = Unturn(turn, u, v, canvas);
      points.emplace_back((rect.x - cx) * z / focal_px, (rect.y - cy) * z / focal_px, z);
      points.back() = ref_from_rect * points.back();
    }
  }
  if (points.empty()) return out;
  std::vector<cv::Point2d> px;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(k), dist, px);
  for (size_t i = 0; i < points.size(); ++i) {
    const int x = static_cast<int>(std::lround(px[i].x)),
              y = static_cast<int>(std::lround(px[i].y));
    if (x < 0 || y < 0 || x >= size.width || y >= size.height) continue;
    cv::Vec3b color;
    if (ref_color.type() == CV_8UC3) {
      color = ref_color.at<cv::Vec3b>(y, x);
    } else {
      color = cv::Vec3b::all(ref_color.at<uchar>(y, x));
    }
    out.points_in_ref.emplace_back(points[i]);
    out.colors.push_back(color);
    out.ref_px.emplace_back(px[i]);
  }
  return out;
}

MotionStereoCheck::MotionStereoCheck(const std::vector<cv::Point2f>& stereo_px,
                                     const std::vector<float>& stereo_depth_m, cv::Size size,
                                     const MotionStereoOptions& options)
    : options_(options),
      cell_px_(options.fill_cell_px > 0 ? options.fill_cell_px : options.agreement_cell_px) {
  options_.Check().WithPrefix("map.motion_stereo.").ThrowIfInvalid();
  if (stereo_px.size() != stereo_depth_m.size()) {
    throw InputError("motion stereo check: " + std::to_string(stereo_px.size()) + " pixels but " +
                     std::to_string(stereo_depth_m.size()) + " depths");
  }
  const cv::Size cells((size.width + cell_px_ - 1) / cell_px_,
                       (size.height + cell_px_ - 1) / cell_px_);
  depth_sum_ = cv::Mat::zeros(cells, CV_64FC1);
  depth_count_ = cv::Mat::zeros(cells, CV_32SC1);
  std::vector<cv::Point2f> support_px;
  std::vector<float> support_z;
  for (size_t i = 0; i < stereo_px.size(); ++i) {
    // +0.5 takes a pixel centre to its cell; the support grid works in cell units.
    const cv::Point2f q((stereo_px[i].x + 0.5f) / cell_px_, (stereo_px[i].y + 0.5f) / cell_px_);
    const int cx = static_cast<int>(std::floor(q.x)), cy = static_cast<int>(std::floor(q.y));
    if (cx < 0 || cy < 0 || cx >= cells.width || cy >= cells.height) continue;
    depth_sum_.at<double>(cy, cx) += stereo_depth_m[i];
    ++depth_count_.at<int>(cy, cx);
    support_px.push_back(q);
    support_z.push_back(stereo_depth_m[i]);
  }
  if (options_.max_support_disagreement > 0 && !support_px.empty()) {
    support_depth_ =
        NearestPointsMedianGrid(support_px, support_z, cells, 1, options_.support_count);
  }
}

MotionPointStatus MotionStereoCheck::Check(const cv::Point2f& ref_px, double depth_m) const {
  const int cx = static_cast<int>(std::floor((ref_px.x + 0.5) / cell_px_));
  const int cy = static_cast<int>(std::floor((ref_px.y + 0.5) / cell_px_));
  if (cx < 0 || cy < 0 || cx >= depth_count_.cols || cy >= depth_count_.rows)
    return MotionPointStatus::kOutside;
  const int n = depth_count_.at<int>(cy, cx);
  if (n > 0) {
    if (options_.fill_cell_px > 0) return MotionPointStatus::kStereoCovered;
    const double stereo_m = depth_sum_.at<double>(cy, cx) / n;
    if (options_.max_stereo_disagreement > 0 &&
        std::abs(depth_m - stereo_m) > options_.max_stereo_disagreement * stereo_m)
      return MotionPointStatus::kStereoDisagrees;
  } else if (!support_depth_.empty()) {
    const double support_m = support_depth_.at<float>(cy, cx);
    if (std::abs(depth_m - support_m) > options_.max_support_disagreement * support_m)
      return MotionPointStatus::kSupportDisagrees;
  }
  return MotionPointStatus::kFused;
}

}  // namespace reefmesh
