#include "geometry/subpixel.h"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "util/check.h"

namespace reefmesh {
namespace {

void CheckRectifyInput(const cv::Mat& gray, const char* which, cv::Size size) {
  if (gray.empty() || gray.channels() != 1 ||
      (gray.depth() != CV_8U && gray.depth() != CV_16U && gray.depth() != CV_32F)) {
    throw InputError(std::string("RectifyPair: the ") + which +
                     " image must be a single-channel 8-bit, 16-bit or float image");
  }
  if (gray.size() != size) {
    throw InputError(std::string("RectifyPair: the ") + which + " image is " +
                     std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                     " but the calibration is for " + std::to_string(size.width) + "x" +
                     std::to_string(size.height));
  }
}

// 255 where a rectified pixel's source lies inside the `source` image.
cv::Mat ValidMask(const cv::Mat& map_x, const cv::Mat& map_y, cv::Size source) {
  return (map_x >= 0) & (map_x <= source.width - 1) & (map_y >= 0) & (map_y <= source.height - 1);
}

// Integral image of the pixels a valid mask marks invalid.
cv::Mat InvalidSum(const cv::Mat& valid) {
  cv::Mat invalid, sum;
  cv::bitwise_not(valid, invalid);
  cv::integral(invalid / 255, sum, CV_32S);
  return sum;
}

// Pixels of the corner detector's 3x3 derivative and block windows clear of the content's edge.
constexpr int kContentEdgePx = 4;

// True when the box [x0, x1] x [y0, y1] (image pixels, inclusive, inside the image) holds an
// invalid pixel of `invalid_sum` (empty: none).
bool TouchesInvalid(const cv::Mat& invalid_sum, double x0, double x1, double y0, double y1) {
  if (invalid_sum.empty()) return false;
  const int c0 = static_cast<int>(std::floor(x0)), c1 = static_cast<int>(std::ceil(x1)) + 1;
  const int r0 = static_cast<int>(std::floor(y0)), r1 = static_cast<int>(std::ceil(y1)) + 1;
  const int n = invalid_sum.at<int>(r1, c1) - invalid_sum.at<int>(r0, c1) -
                invalid_sum.at<int>(r1, c0) + invalid_sum.at<int>(r0, c0);
  return n > 0;
}

cv::Mat Remap(const cv::Mat& gray, const cv::Mat& map_x, const cv::Mat& map_y) {
  cv::Mat as_float, out;
  gray.convertTo(as_float, CV_32F);
  cv::remap(as_float, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return out;
}

// Keys' cubic convolution weights (a = -0.5) of the samples at offsets -1, 0, 1, 2 for a
// fractional position t in [0, 1), or the cubic B-spline's (applied to its coefficients).
std::array<double, 4> CubicWeights(SubpixelInterpolation kernel, double t) {
  if (kernel == SubpixelInterpolation::kCubicBSpline) {
    const double s = 1 - t, t2 = t * t, t3 = t2 * t;
    return {s * s * s / 6, (3 * t3 - 6 * t2 + 4) / 6, (-3 * t3 + 3 * t2 + 3 * t + 1) / 6, t3 / 6};
  }
  constexpr double a = -0.5;
  auto near = [](double x) { return ((a + 2) * x - (a + 3)) * x * x + 1; };       // |x| <= 1
  auto far = [](double x) { return ((a * x - 5 * a) * x + 8 * a) * x - 4 * a; };  // 1 < |x| < 2
  return {far(1 + t), near(t), near(1 - t), far(2 - t)};
}

// Their derivatives with respect to t.
std::array<double, 4> CubicWeightDerivatives(SubpixelInterpolation kernel, double t) {
  if (kernel == SubpixelInterpolation::kCubicBSpline) {
    const double s = 1 - t, t2 = t * t;
    return {-s * s / 2, 1.5 * t2 - 2 * t, -1.5 * t2 + t + 0.5, t2 / 2};
  }
  constexpr double a = -0.5;
  auto near = [](double x) { return (3 * (a + 2) * x - 2 * (a + 3)) * x; };
  auto far = [](double x) { return (3 * a * x - 10 * a) * x + 8 * a; };
  return {far(1 + t), near(t), -near(1 - t), -far(2 - t)};
}

// Cubic B-spline coefficients of one line in place (Unser's recursive prefilter, mirrored ends):
// the spline through them interpolates the samples.
void BSplinePrefilter(float* c, int n) {
  if (n < 2) return;
  const double z = std::sqrt(3.0) - 2;
  // Causal start: the mirrored sum, truncated where z^k is below float precision.
  const int horizon = std::min(n, 16);
  double sum = 0, zk = 1;
  for (int k = 0; k < horizon; ++k, zk *= z) sum += zk * c[k];
  double prev = sum;
  c[0] = static_cast<float>(sum);
  for (int k = 1; k < n; ++k) c[k] = static_cast<float>(prev = c[k] + z * prev);
  double next = z / (z * z - 1) * (c[n - 1] + z * c[n - 2]);
  c[n - 1] = static_cast<float>(6 * next);
  for (int k = n - 2; k >= 0; --k) {
    next = z * (next - c[k]);
    c[k] = static_cast<float>(6 * next);
  }
}

// Rows, then columns as the rows of the transpose (cache-friendly).
cv::Mat BSplineCoefficients(const cv::Mat& image) {
  cv::Mat c = image.clone(), t;
  for (int y = 0; y < c.rows; ++y) BSplinePrefilter(c.ptr<float>(y), c.cols);
  cv::transpose(c, t);
  for (int y = 0; y < t.rows; ++y) BSplinePrefilter(t.ptr<float>(y), t.cols);
  cv::transpose(t, c);
  return c;
}

// Bicubic value and gradient at one sub-pixel position; false if it is less than two pixels
// inside the image.
bool SampleWithGradient(const cv::Mat& image, SubpixelInterpolation kernel, double x, double y,
                        double* value, double* dx, double* dy) {
  if (!(x >= 2 && y >= 2 && x <= image.cols - 3 && y <= image.rows - 3)) return false;
  const int ix = static_cast<int>(std::floor(x)), iy = static_cast<int>(std::floor(y));
  const std::array<double, 4> wx = CubicWeights(kernel, x - ix);
  const std::array<double, 4> dwx = CubicWeightDerivatives(kernel, x - ix);
  const std::array<double, 4> wy = CubicWeights(kernel, y - iy);
  const std::array<double, 4> dwy = CubicWeightDerivatives(kernel, y - iy);
  double v = 0, d = 0, e = 0;
  for (int m = 0; m < 4; ++m) {
    const float* row = image.ptr<float>(iy - 1 + m) + (ix - 1);
    double h = 0, hd = 0;
    for (int n = 0; n < 4; ++n) {
      h += wx[n] * row[n];
      hd += dwx[n] * row[n];
    }
    v += wy[m] * h;
    d += wy[m] * hd;
    e += dwy[m] * h;
  }
  *value = v;
  *dx = d;
  *dy = e;
  return true;
}

// A (w x h) window centred at a sub-pixel position, bicubic: bilinear interpolation smooths a
// window differently at every sub-pixel shift, which biases the disparity towards whole pixels.
// The caller keeps the window two pixels inside the image.
cv::Mat Sample(const cv::Mat& image, SubpixelInterpolation kernel, cv::Size size,
               cv::Point2d center) {
  const double x0 = center.x - (size.width - 1) / 2.0, y0 = center.y - (size.height - 1) / 2.0;
  const int ix = static_cast<int>(std::floor(x0)), iy = static_cast<int>(std::floor(y0));
  const std::array<double, 4> wx = CubicWeights(kernel, x0 - ix);
  const std::array<double, 4> wy = CubicWeights(kernel, y0 - iy);
  // Horizontal pass over the rows needed, then the vertical pass.
  cv::Mat rows(size.height + 3, size.width, CV_64F);
  for (int r = 0; r < rows.rows; ++r) {
    const int y = std::clamp(iy - 1 + r, 0, image.rows - 1);
    const float* src = image.ptr<float>(y);
    double* dst = rows.ptr<double>(r);
    for (int c = 0; c < size.width; ++c) {
      double v = 0;
      for (int k = 0; k < 4; ++k) v += wx[k] * src[std::clamp(ix - 1 + c + k, 0, image.cols - 1)];
      dst[c] = v;
    }
  }
  cv::Mat out(size, CV_64F);
  for (int r = 0; r < size.height; ++r) {
    double* dst = out.ptr<double>(r);
    for (int c = 0; c < size.width; ++c) {
      double v = 0;
      for (int k = 0; k < 4; ++k) v += wy[k] * rows.at<double>(r + k, c);
      dst[c] = v;
    }
  }
  return out;
}

// Rows y0 - r .. y0 + r of `image` interpolated vertically (every row has the same fraction),
// over columns c0..c1 (clamped to the image): (2r+1) x (c1 - c0 + 1), CV_64F. Windows that only
// shift horizontally then take 4 taps per pixel from it.
cv::Mat VerticalLines(const cv::Mat& image, SubpixelInterpolation kernel, double y0, int r, int c0,
                      int c1) {
  const int iy = static_cast<int>(std::floor(y0));
  const std::array<double, 4> wy = CubicWeights(kernel, y0 - iy);
  cv::Mat lines(2 * r + 1, c1 - c0 + 1, CV_64F, cv::Scalar(0));
  for (int v = -r; v <= r; ++v) {
    double* line = lines.ptr<double>(v + r);
    for (int m = 0; m < 4; ++m) {
      const float* src = image.ptr<float>(std::clamp(iy + v - 1 + m, 0, image.rows - 1));
      for (int c = c0; c <= c1; ++c) line[c - c0] += wy[m] * src[std::clamp(c, 0, image.cols - 1)];
    }
  }
  return lines;
}

// (2r+1)^2 windows of the right image for the left window centred at `center` under a disparity
// that varies over it, d + k + g[0] u + g[1] v at window offset (u, v), and a vertical offset dy,
// for k in [-s, s]: pixel (u, v) samples (center.x + u - d - k - g[0] u - g[1] v, center.y + v +
// dy). The caller keeps the windows two pixels inside the image. A whole-pixel shift keeps every
// pixel's fraction, so the rows are interpolated vertically once over the columns all shifts span
// and each pixel's weights are computed once.
std::vector<cv::Mat> SampleShearedShifts(const cv::Mat& image, SubpixelInterpolation kernel,
                                         cv::Point2d center, int r, double d, cv::Vec2d g,
                                         double dy, int s) {
  const int w = 2 * r + 1;
  const double shear = (std::abs(g[0]) + std::abs(g[1])) * r;
  const int c0 = static_cast<int>(std::floor(center.x - r - shear - d - s)) - 2;
  const int c1 = static_cast<int>(std::ceil(center.x + r + shear - d + s)) + 3;
  const cv::Mat lines = VerticalLines(image, kernel, center.y + dy, r, c0, c1);
  std::vector<cv::Mat> out(2 * s + 1);
  for (cv::Mat& m : out) m.create(w, w, CV_64F);
  for (int v = -r; v <= r; ++v) {
    const double* line = lines.ptr<double>(v + r);
    for (int u = -r; u <= r; ++u) {
      const double x = center.x + u - d - g[0] * u - g[1] * v;  // at k = 0
      const int ix = static_cast<int>(std::floor(x));
      const std::array<double, 4> wx = CubicWeights(kernel, x - ix);
      for (int k = -s; k <= s; ++k) {
        const double* q = line + (ix - k - 1 - c0);
        out[k + s].at<double>(v + r, u + r) =
            wx[0] * q[0] + wx[1] * q[1] + wx[2] * q[2] + wx[3] * q[3];
      }
    }
  }
  return out;
}

// The images `kernel` samples: the pair's own, or their spline coefficients (InputError naming
// `caller` when the pair has none).
std::pair<const cv::Mat&, const cv::Mat&> SampledImages(const RectifiedPair& pair,
                                                        SubpixelInterpolation kernel,
                                                        const char* caller) {
  if (kernel != SubpixelInterpolation::kCubicBSpline) return {pair.left, pair.right};
  if (pair.left_spline.size() != pair.left.size() ||
      pair.right_spline.size() != pair.right.size()) {
    throw InputError(std::string(caller) +
                     ": interpolation cubic_bspline needs the pair's spline coefficients "
                     "(RectifiedPair::ComputeSplineCoefficients)");
  }
  return {pair.left_spline, pair.right_spline};
}

// Zero-mean normalized cross-correlation of two equal-size CV_64F windows; `b` may be a column
// range. Plain loops over the rows: the windows are 11x11, where cv::meanStdDev and matrix
// expressions spend more on dispatch and temporaries than on the arithmetic.
double Zncc(const cv::Mat& a, const cv::Mat& b) {
  double sum_a = 0, sum_b = 0;
  for (int y = 0; y < a.rows; ++y) {
    const double* pa = a.ptr<double>(y);
    const double* pb = b.ptr<double>(y);
    for (int x = 0; x < a.cols; ++x) {
      sum_a += pa[x];
      sum_b += pb[x];
    }
  }
  const double n = static_cast<double>(a.total());
  const double mean_a = sum_a / n, mean_b = sum_b / n;
  double aa = 0, bb = 0, ab = 0;
  for (int y = 0; y < a.rows; ++y) {
    const double* pa = a.ptr<double>(y);
    const double* pb = b.ptr<double>(y);
    for (int x = 0; x < a.cols; ++x) {
      const double da = pa[x] - mean_a, db = pb[x] - mean_b;
      aa += da * da;
      bb += db * db;
      ab += da * db;
    }
  }
  if (aa <= 0 || bb <= 0) return -1.0;
  return ab / std::sqrt(aa * bb);
}

}  // namespace

Status SubpixelOptions::Check() const {
  return FirstError({
      CheckAtLeast("window_radius_px", window_radius_px, 1),
      CheckAtLeast("search_radius_px", search_radius_px, 1),
      CheckRange("min_zncc", min_zncc, -1.0, 1.0),
      CheckAtLeast("min_window_stddev", min_window_stddev, 0.0),
      CheckAtLeast("max_iterations", max_iterations, 1),
      CheckPositive("step_tolerance_px", step_tolerance_px),
      CheckPositive("max_disparity_gradient", max_disparity_gradient),
      CheckAtLeast("max_vertical_offset_px", max_vertical_offset_px, 0.0),
      CheckRange("center_window_radius_px", center_window_radius_px, 1, window_radius_px),
      CheckPositive("max_center_disagreement_px", max_center_disagreement_px),
      CheckRange("center_window_min_zncc", center_window_min_zncc, -1.0, 1.0),
  });
}

PairRectifier::PairRectifier(const StereoRig& rig)
    : size_(rig.image_size()), margin_px_(rig.options().refine_margin_px) {
  const StereoCalibration& c = rig.calibration();
  // The same rectification shifted by the margin: the principal points move, nothing else.
  cv::Matx34d p1 = rig.left_projection(), p2 = rig.right_projection();
  for (cv::Matx34d* p : {&p1, &p2}) {
    (*p)(0, 2) += margin_px_ * (*p)(2, 2);
    (*p)(1, 2) += margin_px_ * (*p)(2, 2);
    (*p)(0, 3) += margin_px_ * (*p)(2, 3);
    (*p)(1, 3) += margin_px_ * (*p)(2, 3);
  }
  const cv::Size padded(size_.width + 2 * margin_px_, size_.height + 2 * margin_px_);
  cv::initUndistortRectifyMap(c.K1, DistortionCoefficients(c.D1), rig.rect_from_left(), p1, padded,
                              CV_32FC1, left_x_, left_y_);
  cv::initUndistortRectifyMap(c.K2, DistortionCoefficients(c.D2), rig.rect_from_right(), p2, padded,
                              CV_32FC1, right_x_, right_y_);
  const cv::Mat left_valid = ValidMask(left_x_, left_y_, size_);
  left_invalid_sum_ = InvalidSum(left_valid);
  right_invalid_sum_ = InvalidSum(ValidMask(right_x_, right_y_, size_));
  cv::erode(
      left_valid, left_content_,
      cv::getStructuringElement(cv::MORPH_RECT, {2 * kContentEdgePx + 1, 2 * kContentEdgePx + 1}),
      {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
}

RectifiedPair PairRectifier::Rectify(const cv::Mat& left_gray, const cv::Mat& right_gray,
                                     bool spline_coefficients) const {
  CheckRectifyInput(left_gray, "left", size_);
  CheckRectifyInput(right_gray, "right", size_);
  RectifiedPair pair;
  pair.left = Remap(left_gray, left_x_, left_y_);
  pair.right = Remap(right_gray, right_x_, right_y_);
  pair.origin = cv::Point2d(margin_px_, margin_px_);
  pair.left_invalid_sum = left_invalid_sum_;
  pair.right_invalid_sum = right_invalid_sum_;
  pair.left_content = left_content_;
  if (spline_coefficients) pair.ComputeSplineCoefficients();
  return pair;
}

void PairRectifier::AlignRight(RectifiedPair* pair, const cv::Mat& right_gray,
                               const RowOffset& offset) const {
  CheckRectifyInput(right_gray, "right", size_);
  cv::Mat map_x, map_y;
  MoveMapRows(right_x_, right_y_, offset, 1.0, margin_px_, &map_x, &map_y);
  pair->right = Remap(right_gray, map_x, map_y);
  pair->right_invalid_sum = InvalidSum(ValidMask(map_x, map_y, size_));
  if (!pair->right_spline.empty()) pair->right_spline = BSplineCoefficients(pair->right);
}

void RectifiedPair::ComputeSplineCoefficients() {
  if (left.type() != CV_32FC1 || right.type() != CV_32FC1) {
    throw InputError("RectifiedPair::ComputeSplineCoefficients: the images must be CV_32FC1");
  }
  left_spline = BSplineCoefficients(left);
  right_spline = BSplineCoefficients(right);
}

RectifiedPair RectifyPair(const StereoRig& rig, const cv::Mat& left_gray, const cv::Mat& right_gray,
                          bool spline_coefficients) {
  return PairRectifier(rig).Rectify(left_gray, right_gray, spline_coefficients);
}

SubpixelMatch RefineDisparity(const RectifiedPair& pair, const cv::Point2d& left_rect_in_frame,
                              double disparity_px, const SubpixelOptions& options,
                              cv::Vec2d disparity_gradient) {
  const cv::Point2d left_rect = left_rect_in_frame + pair.origin;  // image coordinates
  options.Check().WithPrefix("subpixel.").ThrowIfInvalid();
  if (pair.left.type() != CV_32FC1 || pair.right.type() != CV_32FC1 ||
      pair.left.size() != pair.right.size()) {
    throw InputError("RefineDisparity: needs a RectifiedPair from RectifyPair");
  }
  if (!std::isfinite(disparity_gradient[0]) || !std::isfinite(disparity_gradient[1])) {
    throw InputError("RefineDisparity: the disparity gradient must be finite");
  }
  const SubpixelInterpolation kernel = options.interpolation;
  const auto [left, right] = SampledImages(pair, kernel, "RefineDisparity");
  SubpixelMatch out;
  out.disparity_px = disparity_px;
  const int r = options.window_radius_px;
  const int s = options.search_radius_px;
  const cv::Vec2d g = disparity_gradient;
  const bool sheared = g[0] != 0 || g[1] != 0;
  const cv::Size size = pair.left.size();
  const double x_right = left_rect.x - disparity_px;
  // Two pixels of interpolation support; on the right also the search, the Lucas-Kanade
  // gradient, up to a pixel of Lucas-Kanade travel (vertically up to the allowed offset) and the
  // shear of the window.
  const double margin_left = r + 2;
  const double margin_right = r + s + 4 + std::ceil((std::abs(g[0]) + std::abs(g[1])) * r);
  const double margin_y = r + 3 + options.max_vertical_offset_px;
  if (!(left_rect.x - margin_left >= 0 && left_rect.x + margin_left <= size.width - 1 &&
        x_right - margin_right >= 0 && x_right + margin_right <= size.width - 1 &&
        left_rect.y - margin_y >= 0 && left_rect.y + margin_y <= size.height - 1)) {
    out.status = SubpixelStatus::kOutOfImage;
    return out;
  }
  // Within the margin a window must still lie on content the cameras saw.
  if (TouchesInvalid(pair.left_invalid_sum, left_rect.x - margin_left, left_rect.x + margin_left,
                     left_rect.y - margin_y, left_rect.y + margin_y) ||
      TouchesInvalid(pair.right_invalid_sum, x_right - margin_right, x_right + margin_right,
                     left_rect.y - margin_y, left_rect.y + margin_y)) {
    out.status = SubpixelStatus::kOutOfImage;
    return out;
  }
  const int w = 2 * r + 1;
  const cv::Mat tmpl = Sample(left, kernel, {w, w}, left_rect);
  cv::Scalar mean, stddev;
  cv::meanStdDev(tmpl, mean, stddev);
  if (stddev[0] < options.min_window_stddev) {
    out.status = SubpixelStatus::kLowTexture;
    return out;
  }

  // ZNCC of a left window of radius `radius` against the right one at whole-pixel shifts k of
  // disparity `d`, k in [-s, s]. Unsheared: one strip, a column range per shift (a larger
  // disparity samples further left, so shift k starts at column s - k).
  const auto search = [&](const cv::Mat& left_window, int radius, double d) {
    const int n = 2 * radius + 1;
    std::vector<double> score(2 * s + 1);
    if (sheared) {
      const std::vector<cv::Mat> windows =
          SampleShearedShifts(right, kernel, left_rect, radius, d, g, 0, s);
      for (int k = -s; k <= s; ++k) score[k + s] = Zncc(left_window, windows[k + s]);
    } else {
      const cv::Mat strip = Sample(right, kernel, {n + 2 * s, n}, {left_rect.x - d, left_rect.y});
      for (int k = -s; k <= s; ++k)
        score[k + s] = Zncc(left_window, strip.colRange(s - k, s - k + n));
    }
    return score;
  };
  const std::vector<double> score = search(tmpl, r, disparity_px);
  const int best = static_cast<int>(std::max_element(score.begin(), score.end()) - score.begin());
  if (best == 0 || best == 2 * s) {
    out.status = SubpixelStatus::kPeakAtBorder;
    out.zncc = score[best];
    return out;
  }
  const double c_minus = score[best - 1], c0 = score[best], c_plus = score[best + 1];
  const double curvature = c_minus - 2 * c0 + c_plus;
  const double offset = curvature < 0 ? 0.5 * (c_minus - c_plus) / curvature : 0.0;
  const double d_peak = disparity_px + (best - s) + offset;
  double d = d_peak;

  // Residual vertical misalignment of the rectified pair (calibration error) turns into a
  // disparity error along oblique texture, so Lucas-Kanade may also shift the window vertically.
  const bool vertical = options.estimate_vertical_offset;
  double dy = 0;
  auto diverged = [&](double d_now, double dy_now) {
    return std::abs(d_now - d_peak) > 1.0 || std::abs(dy_now) > options.max_vertical_offset_px;
  };
  if (options.method == SubpixelMethod::kLucasKanade && !sheared) {
    // Solve I_right(x - d - delta, y + dy + eps) = a * T + b for (delta, eps, a, b), linearised:
    // I_right(x - d, y + dy) = delta * I_x - eps * I_y + a * T + b.
    for (int it = 0; it < options.max_iterations; ++it) {
      const cv::Mat p = Sample(right, kernel, {w + 2, w + 2}, {left_rect.x - d, left_rect.y + dy});
      Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
      Eigen::Vector4d b = Eigen::Vector4d::Zero();
      for (int y = 0; y < w; ++y) {
        const double* up = p.ptr<double>(y);
        const double* row = p.ptr<double>(y + 1);
        const double* down = p.ptr<double>(y + 2);
        const double* t = tmpl.ptr<double>(y);
        for (int x = 0; x < w; ++x) {
          const double ix = 0.5 * (row[x + 2] - row[x]);
          const double iy = vertical ? 0.5 * (down[x + 1] - up[x + 1]) : 0.0;
          const Eigen::Vector4d a(ix, -iy, t[x], 1.0);
          H += a * a.transpose();
          b += a * row[x + 1];
        }
      }
      if (!vertical) H(1, 1) = 1.0;  // pins eps to 0
      const Eigen::Vector4d theta = H.ldlt().solve(b);
      if (!theta.allFinite()) break;
      d += theta[0];
      dy += theta[1];
      if (diverged(d, dy)) {
        out.status = SubpixelStatus::kDiverged;
        out.disparity_px = d;
        return out;
      }
      if (std::abs(theta[0]) < options.step_tolerance_px) break;
    }
  }
  cv::Mat warped;
  if (options.method == SubpixelMethod::kAffineLucasKanade ||
      (options.method == SubpixelMethod::kLucasKanade && sheared)) {
    // The disparity varies over a slanted surface: d(u, v) = d + gx * u + gy * v at window offset
    // (u, v). Solve I_right(x - d(u, v)) = a * T + b for the increments of (d, gx, gy) and a, b.
    // Lucas-Kanade of a sheared window keeps the given slant and solves for d only.
    const bool free_slant = options.method == SubpixelMethod::kAffineLucasKanade;
    double gx = g[0], gy = g[1];
    warped.create(w, w, CV_64F);
    cv::Mat grad_x(w, w, CV_64F), grad_y(w, w, CV_64F, cv::Scalar(0));
    // With the slant and the row fixed only d moves, by at most a pixel from the ZNCC peak before
    // the fit counts as diverged: each window row is interpolated vertically once, over the
    // columns that travel spans, and every iteration then takes 4 taps per pixel.
    const bool rows_fixed = !free_slant && !vertical;
    cv::Mat lines;
    int c0 = 0;
    if (rows_fixed) {
      const double shear = (std::abs(gx) + std::abs(gy)) * r;
      c0 = static_cast<int>(std::floor(left_rect.x - r - shear - d_peak - 1)) - 2;
      const int c1 = static_cast<int>(std::ceil(left_rect.x + r + shear - d_peak + 1)) + 3;
      lines = VerticalLines(right, kernel, left_rect.y, r, c0, c1);
    }
    for (int it = 0; it <= options.max_iterations; ++it) {
      for (int v = -r; v <= r; ++v) {
        const double* line = rows_fixed ? lines.ptr<double>(v + r) : nullptr;
        for (int u = -r; u <= r; ++u) {
          const double xs = left_rect.x + u - (d + gx * u + gy * v);
          if (rows_fixed) {
            const int ix = static_cast<int>(std::floor(xs));
            const int first = ix - 1 - c0;
            if (first < 0 || first + 3 >= lines.cols) {
              out.status = SubpixelStatus::kOutOfImage;
              return out;
            }
            const std::array<double, 4> wx = CubicWeights(kernel, xs - ix);
            const std::array<double, 4> dwx = CubicWeightDerivatives(kernel, xs - ix);
            const double* q = line + first;
            warped.at<double>(v + r, u + r) =
                wx[0] * q[0] + wx[1] * q[1] + wx[2] * q[2] + wx[3] * q[3];
            grad_x.at<double>(v + r, u + r) =
                dwx[0] * q[0] + dwx[1] * q[1] + dwx[2] * q[2] + dwx[3] * q[3];
          } else if (!SampleWithGradient(
                         right, kernel, xs, left_rect.y + v + dy, &warped.at<double>(v + r, u + r),
                         &grad_x.at<double>(v + r, u + r), &grad_y.at<double>(v + r, u + r))) {
            out.status = SubpixelStatus::kOutOfImage;
            return out;
          }
        }
      }
      if (it == options.max_iterations) break;  // the last pass only samples the final warp
      using Vector6d = Eigen::Matrix<double, 6, 1>;
      Vector6d theta = Vector6d::Zero();
      if (rows_fixed) {
        // Only (d, a, b) move: the 3x3 normal equations, without the pinned rows' zeros.
        // Plain sums: Eigen's rank update of a 3x3 is an out-of-line call per pixel.
        double xx = 0, xt = 0, x1 = 0, tt = 0, t1 = 0, xw = 0, tw = 0, w1 = 0;
        for (int y = 0; y < w; ++y) {
          const double* gx_row = grad_x.ptr<double>(y);
          const double* t_row = tmpl.ptr<double>(y);
          const double* w_row = warped.ptr<double>(y);
          for (int x = 0; x < w; ++x) {
            const double ix = gx_row[x], t = t_row[x], wv = w_row[x];
            xx += ix * ix;
            xt += ix * t;
            x1 += ix;
            tt += t * t;
            t1 += t;
            xw += ix * wv;
            tw += t * wv;
            w1 += wv;
          }
        }
        Eigen::Matrix3d H;
        H << xx, xt, x1, xt, tt, t1, x1, t1, static_cast<double>(w * w);
        const Eigen::Vector3d t = H.ldlt().solve(Eigen::Vector3d(xw, tw, w1));
        theta << t[0], 0.0, 0.0, 0.0, t[1], t[2];
      } else {
        Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
        Vector6d b = Vector6d::Zero();
        for (int v = -r; v <= r; ++v) {
          for (int u = -r; u <= r; ++u) {
            const double ix = grad_x.at<double>(v + r, u + r);
            const double iy = vertical ? grad_y.at<double>(v + r, u + r) : 0.0;
            Vector6d a;
            a << ix, free_slant ? ix * u : 0.0, free_slant ? ix * v : 0.0, -iy,
                tmpl.at<double>(v + r, u + r), 1.0;
            H += a * a.transpose();
            b += a * warped.at<double>(v + r, u + r);
          }
        }
        // Pinned parameters get a unit diagonal and no gradient: their increment is 0.
        if (!vertical) H(3, 3) = 1.0;
        if (!free_slant) H(1, 1) = H(2, 2) = 1.0;
        theta = H.ldlt().solve(b);
      }
      if (!theta.allFinite()) break;
      d += theta[0];
      gx += theta[1];
      gy += theta[2];
      dy += theta[3];
      if (diverged(d, dy) || std::abs(gx) > options.max_disparity_gradient ||
          std::abs(gy) > options.max_disparity_gradient) {
        out.status = SubpixelStatus::kDiverged;
        out.disparity_px = d;
        return out;
      }
      // Converged: one more pass samples the final warp.
      if (std::abs(theta[0]) < options.step_tolerance_px) it = options.max_iterations - 1;
    }
  } else {
    warped = Sample(right, kernel, {w, w}, {left_rect.x - d, left_rect.y + dy});
  }
  out.disparity_px = d;
  out.vertical_offset_px = dy;
  out.zncc = Zncc(tmpl, warped);
  if (out.zncc >= options.min_zncc && options.check_center_window) {
    // Near a depth edge the large window follows the surface that fills most of it, which need
    // not be the one at the point. A small centred window must find the same disparity.
    const int rc = options.center_window_radius_px, wc = 2 * rc + 1;
    const cv::Mat small = Sample(left, kernel, {wc, wc}, left_rect);
    std::vector<double> c;
    if (sheared || dy != 0) {
      c.resize(2 * s + 1);
      const std::vector<cv::Mat> windows =
          SampleShearedShifts(right, kernel, left_rect, rc, d, g, dy, s);
      for (int k = -s; k <= s; ++k) c[k + s] = Zncc(small, windows[k + s]);
    } else {
      c = search(small, rc, d);
    }
    const int k_best = static_cast<int>(std::max_element(c.begin(), c.end()) - c.begin());
    double small_d = d + (k_best - s);
    if (k_best > 0 && k_best < 2 * s) {
      const double curv = c[k_best - 1] - 2 * c[k_best] + c[k_best + 1];
      if (curv < 0) small_d += 0.5 * (c[k_best - 1] - c[k_best + 1]) / curv;
    }
    // A small window that correlates weakly even at its best (noise, haze) cannot judge.
    const bool judges = c[k_best] >= options.center_window_min_zncc;
    if (judges && (k_best == 0 || k_best == 2 * s ||
                   std::abs(small_d - d) > options.max_center_disagreement_px)) {
      out.status = SubpixelStatus::kDepthEdge;
      return out;
    }
  }
  out.status =
      out.zncc >= options.min_zncc ? SubpixelStatus::kRefined : SubpixelStatus::kLowCorrelation;
  return out;
}

double BestZnccElsewhere(const RectifiedPair& pair, const cv::Point2d& left_rect_in_frame,
                         int radius_px, double d_min_px, double d_max_px, double d_center_px,
                         double exclude_px, cv::Vec2d disparity_gradient,
                         SubpixelInterpolation kernel) {
  const cv::Point2d left_rect = left_rect_in_frame + pair.origin;
  const int r = radius_px, w = 2 * r + 1, n = w * w;
  const cv::Vec2d g = disparity_gradient;
  const cv::Size size = pair.left.size();
  const auto [left, right] = SampledImages(pair, kernel, "BestZnccElsewhere");
  const int d_first = static_cast<int>(std::ceil(d_min_px));
  const int d_last = static_cast<int>(std::floor(d_max_px));
  if (d_last < d_first || !(left_rect.x - r - 2 >= 0 && left_rect.x + r + 2 <= size.width - 1 &&
                            left_rect.y - r - 2 >= 0 && left_rect.y + r + 2 <= size.height - 1)) {
    return -1.0;
  }
  // The template, zero-mean and scaled to unit norm: ZNCC = dot(t, window) / |window - mean|.
  cv::Mat t = Sample(left, kernel, {w, w}, left_rect);
  t -= cv::mean(t)[0];
  const double t_norm = cv::norm(t);
  if (t_norm <= 0) return -1.0;
  t /= t_norm;
  // Window pixel (u, v) at disparity d samples x = x0(u, v) - d: its fraction, hence its cubic
  // weights, does not depend on d, so each row is interpolated vertically once over the columns
  // of the whole range and every disparity then takes 4 taps per pixel.
  const double shear = (std::abs(g[0]) + std::abs(g[1])) * r;
  const int c0 = static_cast<int>(std::floor(left_rect.x - r - shear - d_last)) - 2;
  const int c1 = static_cast<int>(std::ceil(left_rect.x + r + shear - d_first)) + 3;
  const cv::Mat lines = VerticalLines(right, kernel, left_rect.y, r, c0, c1);
  std::vector<int> base(n);  // column of the first tap at d = 0, relative to c0
  std::vector<std::array<double, 4>> wx(n);
  for (int v = -r, k = 0; v <= r; ++v) {
    for (int u = -r; u <= r; ++u, ++k) {
      const double x = left_rect.x + u - g[0] * u - g[1] * v;
      const int ix = static_cast<int>(std::floor(x));
      base[k] = ix - 1 - c0;
      wx[k] = CubicWeights(kernel, x - ix);
    }
  }
  double best = -1.0;
  for (int d = d_first; d <= d_last; ++d) {
    if (std::abs(d - d_center_px) <= exclude_px) continue;
    const double x_right = left_rect.x - d;
    if (!(x_right - r - shear - 3 >= 0 && x_right + r + shear + 3 <= size.width - 1)) continue;
    if (TouchesInvalid(pair.right_invalid_sum, x_right - r - shear - 3, x_right + r + shear + 3,
                       left_rect.y - r - 3, left_rect.y + r + 3)) {
      continue;
    }
    double dot = 0, sum = 0, sum2 = 0;
    for (int v = 0, k = 0; v < w; ++v) {
      const double* line = lines.ptr<double>(v);
      const double* tv = t.ptr<double>(v);
      for (int u = 0; u < w; ++u, ++k) {
        const double* q = line + base[k] - d;
        const double value = wx[k][0] * q[0] + wx[k][1] * q[1] + wx[k][2] * q[2] + wx[k][3] * q[3];
        dot += tv[u] * value;
        sum += value;
        sum2 += value * value;
      }
    }
    const double var = sum2 - sum * sum / n;
    if (var > 0) best = std::max(best, dot / std::sqrt(var));
  }
  return best;
}

}  // namespace reefmesh
