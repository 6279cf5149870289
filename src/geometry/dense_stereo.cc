#include "geometry/dense_stereo.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "util/check.h"

namespace reefmesh {

Status DenseStereoOptions::Check() const {
  return FirstError(
      {CheckRange("max_width_px", max_width_px, 32, 100000),
       CheckPositive("min_depth_m", min_depth_m),
       max_depth_m > min_depth_m
           ? Status::Ok()
           : Status::Invalid("max_depth_m = " + FormatValue(max_depth_m) +
                             ": must exceed min_depth_m = " + FormatValue(min_depth_m)),
       CheckRange("block_size", block_size, 1, 31), CheckOdd("block_size", block_size),
       CheckRange("snow_block_size", snow_block_size, 1, 31),
       CheckOdd("snow_block_size", snow_block_size),
       CheckRange("snow_uniqueness_ratio", snow_uniqueness_ratio, 0, 100),
       CheckRange("uniqueness_ratio", uniqueness_ratio, 0, 100),
       CheckAtLeast("speckle_window_px", speckle_window_px, 0),
       CheckAtLeast("speckle_range_px", speckle_range_px, 0),
       CheckAtLeast("max_lr_difference_px", max_lr_difference_px, -1),
       CheckAtLeast("sample_stride_px", sample_stride_px, 1),
       CheckAtLeast("points_bound_min_points", points_bound_min_points, 1),
       CheckAtLeast("points_support_count", points_support_count, 1),
       CheckAtLeast("points_support_cell_px", points_support_cell_px, 1)});
}

cv::Mat PaddedSgbmDisparity16(const cv::Mat& left, const cv::Mat& right, int min_disparity,
                              int num_disparities, const SgbmSettings& settings) {
  const int b = settings.block_size;
  // P1/P2 as OpenCV's samples suggest for one channel: smoothness penalties per block area.
  auto sgbm = cv::StereoSGBM::create(
      min_disparity, num_disparities, b, 8 * b * b, 32 * b * b, settings.max_lr_difference_px, 0,
      settings.uniqueness_ratio, settings.speckle_window_px, settings.speckle_range_px,
      settings.three_way ? cv::StereoSGBM::MODE_SGBM_3WAY : cv::StereoSGBM::MODE_SGBM);
  const int pad = std::max(0, min_disparity + num_disparities);
  cv::Mat l, r, padded16;
  cv::copyMakeBorder(left, l, 0, 0, pad, 0, cv::BORDER_REPLICATE);
  cv::copyMakeBorder(right, r, 0, 0, pad, 0, cv::BORDER_REPLICATE);
  sgbm->compute(l, r, padded16);
  return padded16(cv::Rect(pad, 0, left.cols, left.rows)).clone();
}

cv::Mat NearestPointsMedianGrid(const std::vector<cv::Point2f>& px,
                                const std::vector<float>& values, cv::Size size, int cell_px,
                                int count) {
  if (static_cast<int>(px.size()) < count || px.size() != values.size()) return {};
  const int cols = (size.width + cell_px - 1) / cell_px,
            rows = (size.height + cell_px - 1) / cell_px;
  // Points bucketed by cell (those off the grid into its border cells, which only makes them
  // look nearer than they are): each cell's search grows ring by ring, and stops once no point
  // outside the rings searched can be nearer than the count-th nearest found.
  std::vector<std::vector<int>> buckets(static_cast<size_t>(rows) * static_cast<size_t>(cols));
  for (size_t i = 0; i < px.size(); ++i) {
    const int c = std::clamp(static_cast<int>(std::floor(px[i].x / cell_px)), 0, cols - 1);
    const int r = std::clamp(static_cast<int>(std::floor(px[i].y / cell_px)), 0, rows - 1);
    buckets[static_cast<size_t>(r) * static_cast<size_t>(cols) + static_cast<size_t>(c)].push_back(
        static_cast<int>(i));
  }
  cv::Mat grid(rows, cols, CV_32F);
  std::vector<std::pair<float, float>> found;  // squared distance, value
  std::vector<float> nearest(static_cast<size_t>(count));
  const auto k = static_cast<std::ptrdiff_t>(count);
  const int max_ring = std::max(rows, cols);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const float x = (static_cast<float>(c) + 0.5f) * static_cast<float>(cell_px);
      const float y = (static_cast<float>(r) + 0.5f) * static_cast<float>(cell_px);
      found.clear();
      for (int ring = 0; ring <= max_ring; ++ring) {
        for (int rr = r - ring; rr <= r + ring; ++rr) {
          if (rr < 0 || rr >= rows) continue;
          const bool edge_row = rr == r - ring || rr == r + ring;
          for (int cc = c - ring; cc <= c + ring; cc += edge_row ? 1 : 2 * ring) {
            if (cc >= 0 && cc < cols) {
              for (const int i : buckets[static_cast<size_t>(rr) * static_cast<size_t>(cols) +
                                         static_cast<size_t>(cc)]) {
                const float dx = px[static_cast<size_t>(i)].x - x,
                            dy = px[static_cast<size_t>(i)].y - y;
                found.emplace_back(dx * dx + dy * dy, values[static_cast<size_t>(i)]);
              }
            }
            if (ring == 0) break;
          }
        }
        if (static_cast<std::ptrdiff_t>(found.size()) < k) continue;
        std::nth_element(found.begin(), found.begin() + (k - 1), found.end());
        const float reach = (static_cast<float>(ring) + 0.5f) * static_cast<float>(cell_px);
        if (found[static_cast<size_t>(k - 1)].first <= reach * reach) break;
      }
      for (size_t i = 0; i < nearest.size(); ++i) nearest[i] = found[i].second;
      std::sort(nearest.begin(), nearest.end());
      grid.at<float>(r, c) = count % 2 == 1 ? nearest[static_cast<size_t>(count / 2)]
                                            : 0.5f * (nearest[static_cast<size_t>(count / 2 - 1)] +
                                                      nearest[static_cast<size_t>(count / 2)]);
    }
  }
  return grid;
}

cv::Mat BlockInsideContent(const cv::Mat& content, int block_size) {
  cv::Mat inside;
  const int side = block_size + 2;
  cv::erode(content, inside, cv::Mat::ones(side, side, CV_8UC1), cv::Point(-1, -1), 1,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  return inside;
}

// Pixels of a rectification (maps into a `source`-sized image) whose whole matching block sees
// image content: a block there must not overlap the black border.
cv::Mat BlockInsideMappedContent(cv::Size source, const cv::Mat& map_x, const cv::Mat& map_y,
                                 int block_size) {
  cv::Mat content;
  cv::remap(cv::Mat(source, CV_8UC1, cv::Scalar(255)), content, map_x, map_y, cv::INTER_NEAREST,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  return BlockInsideContent(content, block_size);
}

DenseStereo::DenseStereo(const StereoRig& rig, const DenseStereoOptions& options)
    : options_(options), rig_(rig) {
  options_.Check().WithPrefix("dense.").ThrowIfInvalid();
  scale_ = std::min(1.0, static_cast<double>(options_.max_width_px) / rig.image_size().width);
  const double s = scale_;
  size_ = cv::Size(static_cast<int>(std::lround(rig.image_size().width * s)),
                   static_cast<int>(std::lround(rig.image_size().height * s)));
  // Scaling the rectified projections scales the rectified image about pixel (0, 0); OpenCV's
  // pixel centres then sit at (s * u), close enough at the disparity precision used here.
  cv::Matx34d p1 = rig.left_projection(), p2 = rig.right_projection();
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 4; ++c) {
      p1(r, c) *= s;
      p2(r, c) *= s;
    }
  focal_px_ = p1(0, 0);
  cx_px_ = p1(0, 2);
  cy_px_ = p1(1, 2);
  baseline_m_ = rig.rectified_baseline_m();
  left_from_rect_ = rig.rect_from_left().t();
  const StereoCalibration& c = rig.calibration();
  cv::initUndistortRectifyMap(cv::Mat(c.K1), DistortionCoefficients(c.D1),
                              cv::Mat(rig.rect_from_left()), cv::Mat(p1), size_, CV_32FC1, map_lx_,
                              map_ly_);
  cv::initUndistortRectifyMap(cv::Mat(c.K2), DistortionCoefficients(c.D2),
                              cv::Mat(rig.rect_from_right()), cv::Mat(p2), size_, CV_32FC1, map_rx_,
                              map_ry_);
  // Disparity d = f B / Z; SGBM searches [min_disparity, min_disparity + num_disparities).
  const double d_min = focal_px_ * baseline_m_ / options_.max_depth_m;
  const double d_max = focal_px_ * baseline_m_ / options_.min_depth_m;
  block_inside_left_ =
      BlockInsideMappedContent(rig.image_size(), map_lx_, map_ly_, options_.block_size);
  block_inside_right_ =
      BlockInsideMappedContent(rig.image_size(), map_rx_, map_ry_, options_.block_size);
  min_disparity_ = static_cast<int>(std::floor(d_min));
  num_disparities_ =
      std::max(16, static_cast<int>(std::ceil((d_max - min_disparity_) / 16.0)) * 16);
}

std::pair<double, double> DepthQuantiles(std::vector<double>& depths_m, double lo, double hi) {
  const auto at = [&](double q) {
    const auto k = static_cast<std::ptrdiff_t>(q * static_cast<double>(depths_m.size() - 1));
    std::nth_element(depths_m.begin(), depths_m.begin() + k, depths_m.end());
    return depths_m[static_cast<size_t>(k)];
  };
  const double lo_m = at(lo);
  return {lo_m, at(hi)};
}

int16_t RowDisparityPercentile(std::vector<int16_t>& valid, double percentile) {
  const size_t k =
      std::min(valid.size() - 1,
               static_cast<size_t>(percentile / 100.0 * static_cast<double>(valid.size())));
  std::nth_element(valid.begin(), valid.begin() + static_cast<std::ptrdiff_t>(k), valid.end());
  return valid[k];
}

DensePoints DenseStereo::Compute(const cv::Mat& left_gray, const cv::Mat& right_gray,
                                 const cv::Mat& left_color,
                                 const std::vector<cv::Vec3d>& points_in_left,
                                 const RowOffset& right_row_offset) const {
  if (left_gray.size() != rig_.image_size() || right_gray.size() != rig_.image_size() ||
      left_gray.type() != CV_8UC1 || right_gray.type() != CV_8UC1) {
    throw InputError("dense stereo needs 8-bit grey images of the calibration's size");
  }
  int min_disparity = min_disparity_, num_disparities = num_disparities_;
  if (options_.points_depth_margin >= 0 &&
      static_cast<int>(points_in_left.size()) >= options_.points_bound_min_points) {
    std::vector<double> point_depths_m;
    for (const cv::Vec3d& p : points_in_left) point_depths_m.push_back(p[2]);
    const auto [p2_m, p98_m] = DepthQuantiles(point_depths_m, 0.02, 0.98);
    const double m = options_.points_depth_margin;
    const double near_m = std::max(options_.min_depth_m, p2_m / (1 + m));
    const double far_m = std::min(options_.max_depth_m, p98_m * (1 + m));
    if (far_m > near_m) {
      // Within the fixed range, so the padding and the content masks still hold.
      min_disparity =
          std::max(min_disparity_, static_cast<int>(std::floor(focal_px_ * baseline_m_ / far_m)));
      const double d_max = focal_px_ * baseline_m_ / near_m;
      num_disparities = std::clamp(static_cast<int>(std::ceil((d_max - min_disparity) / 16.0)) * 16,
                                   16, min_disparity_ + num_disparities_ - min_disparity);
      num_disparities = std::max(16, num_disparities / 16 * 16);
    }
  }
  cv::Mat l, r;
  cv::remap(left_gray, l, map_lx_, map_ly_, cv::INTER_LINEAR);
  cv::Mat block_inside_right = block_inside_right_;
  if (right_row_offset.IsZero()) {
    cv::remap(right_gray, r, map_rx_, map_ry_, cv::INTER_LINEAR);
  } else {
    // The offset is in full-resolution pixels; the right image is still resampled once.
    cv::Mat map_x, map_y;
    MoveMapRows(map_rx_, map_ry_, right_row_offset, scale_, 0, &map_x, &map_y);
    cv::remap(right_gray, r, map_x, map_y, cv::INTER_LINEAR);
    block_inside_right =
        BlockInsideMappedContent(rig_.image_size(), map_x, map_y, options_.block_size);
  }
  cv::Mat disparity16 = PaddedSgbmDisparity16(
      l, r, min_disparity, num_disparities,
      {options_.block_size, options_.uniqueness_ratio, options_.speckle_window_px,
       options_.speckle_range_px, options_.max_lr_difference_px});
  // Drop matches whose block, in either image, reaches off the image content, and the left edge
  // strip that the right camera cannot see (where the true partner would lie left of the right
  // image, SGBM still finds some partner, at too small a disparity).
  const int16_t invalid = static_cast<int16_t>((min_disparity - 1) * 16);
  const cv::Mat support = SupportDisparity16(points_in_left, disparity16.size());
  const int cell = options_.points_support_cell_px;
  const double max_disagreement16 = 16 * options_.max_points_disagreement_px;
  std::vector<int16_t> valid;
  int64_t unsupported_px = 0;
  for (int v = 0; v < disparity16.rows; ++v) {
    int16_t* row = disparity16.ptr<int16_t>(v);
    const uchar* inside_left = block_inside_left_.ptr<uchar>(v);
    const uchar* inside_right = block_inside_right.ptr<uchar>(v);
    valid.clear();
    for (int u = 0; u < disparity16.cols; ++u) {
      if (row[u] <= min_disparity * 16) continue;
      const int partner = static_cast<int>(std::lround(u - row[u] / 16.0));
      if (!inside_left[u] || partner < 0 || !inside_right[partner]) {
        row[u] = invalid;
      } else {
        valid.push_back(row[u]);
      }
    }
    if (valid.empty()) continue;
    const int16_t edge_disparity16 =
        RowDisparityPercentile(valid, options_.edge_disparity_percentile);
    const int edge = static_cast<int>(std::ceil(edge_disparity16 / 16.0)) + options_.block_size / 2;
    for (int u = 0; u < std::min(edge, disparity16.cols); ++u) row[u] = invalid;
    if (support.empty()) continue;
    const float* support_row = support.ptr<float>(v / cell);
    for (int u = 0; u < disparity16.cols; ++u) {
      if (row[u] > min_disparity * 16 &&
          std::abs(row[u] - support_row[u / cell]) > max_disagreement16) {
        row[u] = invalid;
        ++unsupported_px;
      }
    }
  }
  DensePoints out;
  out.disparity16 = disparity16;
  out.min_disparity = min_disparity;
  out.unsupported_px = unsupported_px;
  std::vector<cv::Vec3d> points;
  const int stride = options_.sample_stride_px;
  for (int v = 0; v < disparity16.rows; v += stride) {
    const int16_t* row = disparity16.ptr<int16_t>(v);
    for (int u = 0; u < disparity16.cols; u += stride) {
      if (row[u] <= min_disparity * 16) continue;  // invalid or at the search border
      const double d = row[u] / 16.0;
      if (u - d < 0) continue;  // its partner would be left of the right image: a padding match
      const double z = focal_px_ * baseline_m_ / d;
      if (z < options_.min_depth_m || z > options_.max_depth_m) continue;
      const cv::Vec3d in_rect((u - cx_px_) * z / focal_px_, (v - cy_px_) * z / focal_px_, z);
      points.push_back(left_from_rect_ * in_rect);
    }
  }
  if (points.empty()) return out;
  const std::vector<cv::Point2d> px = rig_.ProjectLeft(points);
  for (size_t i = 0; i < points.size(); ++i) {
    const int x = static_cast<int>(std::lround(px[i].x)),
              y = static_cast<int>(std::lround(px[i].y));
    if (x < 0 || y < 0 || x >= left_color.cols || y >= left_color.rows) continue;
    cv::Vec3b color;
    if (left_color.type() == CV_8UC3) {
      color = left_color.at<cv::Vec3b>(y, x);
    } else if (left_color.type() == CV_8UC1) {
      const uchar g = left_color.at<uchar>(y, x);
      color = {g, g, g};
    }
    out.points_in_left.emplace_back(points[i]);
    out.colors.push_back(color);
    out.left_px.emplace_back(px[i]);
  }
  return out;
}

cv::Mat DenseStereo::SupportDisparity16(const std::vector<cv::Vec3d>& points_in_left,
                                        cv::Size size) const {
  if (options_.max_points_disagreement_px <= 0) return {};
  const cv::Matx33d rect_from_left = left_from_rect_.t();
  std::vector<cv::Point2f> px;
  std::vector<float> disparity16;
  for (const cv::Vec3d& p : points_in_left) {
    const cv::Vec3d q = rect_from_left * p;
    if (!(q[2] > 0)) continue;
    px.emplace_back(static_cast<float>(focal_px_ * q[0] / q[2] + cx_px_),
                    static_cast<float>(focal_px_ * q[1] / q[2] + cy_px_));
    disparity16.push_back(static_cast<float>(16 * focal_px_ * baseline_m_ / q[2]));
  }
  return NearestPointsMedianGrid(px, disparity16, size, options_.points_support_cell_px,
                                 options_.points_support_count);
}

std::vector<cv::Vec3f> DenseStereo::PointsAtLeftPixels(
    const DensePoints& dense, const std::vector<cv::Point2f>& left_px) const {
  const cv::Mat& disparity16 = dense.disparity16;
  const int min_disparity = dense.min_disparity;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<cv::Vec3f> out(left_px.size(), cv::Vec3f(nan, nan, nan));
  if (disparity16.empty() || left_px.empty()) return out;
  const std::vector<cv::Point2d> rect = rig_.LeftToRectified(ToPoint2d(left_px));
  for (size_t i = 0; i < rect.size(); ++i) {
    const int u = static_cast<int>(std::lround(rect[i].x * scale_));
    const int v = static_cast<int>(std::lround(rect[i].y * scale_));
    if (u < 0 || v < 0 || u >= disparity16.cols || v >= disparity16.rows) continue;
    const int16_t raw = disparity16.at<int16_t>(v, u);
    if (raw <= min_disparity * 16) continue;
    if (u - raw / 16.0 < 0) continue;  // matched against the padding
    const double z = focal_px_ * baseline_m_ / (raw / 16.0);
    if (z < options_.min_depth_m || z > options_.max_depth_m) continue;
    // The keypoint's own rectified position, not the pixel centre, keeps its ray exact.
    const double us = rect[i].x * scale_, vs = rect[i].y * scale_;
    const cv::Vec3d in_rect((us - cx_px_) * z / focal_px_, (vs - cy_px_) * z / focal_px_, z);
    out[i] = cv::Vec3f(left_from_rect_ * in_rect);
  }
  return out;
}

}  // namespace reefmesh
