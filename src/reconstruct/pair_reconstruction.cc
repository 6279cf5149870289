#include "reconstruct/pair_reconstruction.h"

#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <utility>

namespace reefmesh {
namespace {

class StageTimer {
 public:
  StageTimer() : start_(std::chrono::steady_clock::now()) {}
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

std::string SizeText(const cv::Size& s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

cv::Vec3b ColorAt(const cv::Mat& image, const cv::Point2d& p) {
  const int x = std::clamp(static_cast<int>(std::lround(p.x)), 0, image.cols - 1);
  const int y = std::clamp(static_cast<int>(std::lround(p.y)), 0, image.rows - 1);
  const double scale = image.depth() == CV_16U ? 1.0 / 257.0 : 1.0;
  auto to8 = [&](double v) { return cv::saturate_cast<uint8_t>(v * scale); };
  if (image.channels() == 1) {
    const double g = image.depth() == CV_16U ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x);
    return {to8(g), to8(g), to8(g)};
  }
  if (image.depth() == CV_16U) {
    const cv::Vec3w c = image.at<cv::Vec3w>(y, x);
    return {to8(c[0]), to8(c[1]), to8(c[2])};
  }
  return image.at<cv::Vec3b>(y, x);
}

std::vector<cv::Point2d> KeypointPositions(const Features& features) {
  std::vector<cv::Point2d> px;
  px.reserve(features.keypoints.size());
  for (const cv::KeyPoint& k : features.keypoints) px.emplace_back(k.pt);
  return px;
}

}  // namespace

Status PairOptions::Check() const {
  const std::pair<const char*, Status> checks[] = {
      {"enhance.", enhance.Check()},
      {"features.", features.Check()},
      {"match.", match.Check()},
      {"outlier_rule.", outlier_rule.Check()},
      {"filters.", filters.Check()},
      {"propagation.", propagation.Check()},
      {"plane_smoothing.", plane_smoothing.Check()},
      {"rectification.", rectification.Check()},
      {"triangulate.", triangulate.Check()},
      {"mesh.", mesh.Check()},
  };
  for (const auto& [prefix, status] : checks) {
    if (!status.ok()) return status.WithPrefix(prefix);
  }
  return Status::Ok();
}

cv::Mat ToGray8(const cv::Mat& image) {
  cv::Mat gray = image;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  if (gray.depth() == CV_16U) gray.convertTo(gray, CV_8U, 1.0 / 257.0);
  if (gray.depth() == CV_32F || gray.depth() == CV_64F) gray.convertTo(gray, CV_8U, 255.0);
  return gray;
}

void CheckPairImages(const cv::Mat& left, const cv::Mat& right,
                     const StereoCalibration* calibration) {
  if (left.empty() || right.empty()) throw InputError("stereo pair: an image is empty");
  if (left.size() != right.size()) {
    throw InputError("stereo pair: left image is " + SizeText(left.size()) +
                     " but right image is " + SizeText(right.size()));
  }
  if (calibration != nullptr) {
    const cv::Size calib_size(calibration->image_width, calibration->image_height);
    if (left.size() != calib_size) {
      throw InputError("stereo pair: images are " + SizeText(left.size()) +
                       " but the calibration is for " + SizeText(calib_size));
    }
  }
}

namespace {

// One pass of ReconstructPair with snow suppressed or not.
PairResult ReconstructPairOnce(const cv::Mat& left, const cv::Mat& right,
                               const StereoCalibration* calibration, const PairOptions& options,
                               const PairRectifier* rectifier, bool remove_snow) {
  StageTimer t_enhance;
  // Snow is removed once, from the grey images both the enhancement and the sub-pixel stage read.
  const cv::Mat left_gray = RemoveSnowIf(remove_snow, ToGray8(left), options.enhance.snow);
  const cv::Mat right_gray = RemoveSnowIf(remove_snow, ToGray8(right), options.enhance.snow);
  EnhanceOptions enhance = options.enhance;
  enhance.snow.mode = SnowMode::kOff;
  const cv::Mat left_enh = Enhance(left_gray, enhance);
  const cv::Mat right_enh = Enhance(right_gray, enhance);
  const double enhance_ms = t_enhance.ElapsedMs();

  StageTimer t_detect;
  Features left_features = DetectFeatures(left_enh, options.features);
  Features right_features = DetectFeatures(right_enh, options.features);
  const double detect_ms = t_detect.ElapsedMs();

  const bool on_enhanced = options.filters.subpixel.on_enhanced;
  PairResult r = ReconstructFromFeatures(left, right, on_enhanced ? left_enh : left_gray,
                                         on_enhanced ? right_enh : right_gray,
                                         std::move(left_features), std::move(right_features),
                                         calibration, options, rectifier, left_enh, right_enh);
  r.timings.enhance_ms = enhance_ms;
  r.timings.detect_ms = detect_ms;
  r.snow_removed = remove_snow;
  r.left_enhanced = left_enh;
  r.right_enhanced = right_enh;
  return r;
}

void AddTimings(const PairTimings& other, PairTimings& t) {
  t.enhance_ms += other.enhance_ms;
  t.detect_ms += other.detect_ms;
  t.match_ms += other.match_ms;
  t.filter_ms += other.filter_ms;
  t.propagate_ms += other.propagate_ms;
  t.smooth_ms += other.smooth_ms;
  t.triangulate_ms += other.triangulate_ms;
  t.mesh_ms += other.mesh_ms;
}

}  // namespace

PairResult ReconstructPair(const cv::Mat& left, const cv::Mat& right,
                           const StereoCalibration* calibration, const PairOptions& options,
                           const PairRectifier* rectifier) {
  options.Check().ThrowIfInvalid();
  CheckPairImages(left, right, calibration);
  const SnowOptions& snow = options.enhance.snow;
  PairResult r =
      ReconstructPairOnce(left, right, calibration, options, rectifier, snow.mode == SnowMode::kOn);
  // Auto: marine snow takes the keypoints and the floor keeps few points (clear water keeps
  // 17-29 % of its left keypoints as points, snowy turbid water 1-2 %): try without the snow.
  if (snow.mode == SnowMode::kAuto && calibration != nullptr &&
      r.num_valid_matched_points() <
          snow.auto_max_point_fraction * static_cast<double>(r.left.keypoints.size())) {
    PairResult s = ReconstructPairOnce(left, right, calibration, options, rectifier, true);
    if (s.num_valid_matched_points() > r.num_valid_matched_points()) std::swap(r, s);
    AddTimings(s.timings, r.timings);  // the time of both passes
    r.snow_retried = true;
  }
  return r;
}

int PairResult::num_valid_matched_points() const {
  int n = 0;
  for (size_t i = 0; i < triangulation.points.size(); ++i) {
    n += triangulated_match[i] >= 0 && triangulation.points[i].status == PointStatus::kValid;
  }
  return n;
}

PairResult ReconstructFromFeatures(const cv::Mat& left, const cv::Mat& right,
                                   const cv::Mat& left_gray, const cv::Mat& right_gray,
                                   Features left_features, Features right_features,
                                   const StereoCalibration* calibration, const PairOptions& options,
                                   const PairRectifier* rectifier, const cv::Mat& left_enhanced,
                                   const cv::Mat& right_enhanced) {
  options.Check().ThrowIfInvalid();
  CheckPairImages(left, right, calibration);
  PairResult r;
  r.left = std::move(left_features);
  r.right = std::move(right_features);

  StageTimer t_match;
  std::optional<StereoRig> rig;
  if (calibration != nullptr) rig.emplace(*calibration, options.rectification);
  if (rig && options.match.epipolar_guided) {
    const std::vector<cv::Point2d> left_rect = rig->LeftToRectified(KeypointPositions(r.left));
    const std::vector<cv::Point2d> right_rect = rig->RightToRectified(KeypointPositions(r.right));
    const EpipolarBand band{left_rect, right_rect, options.filters.min_disparity_px,
                            options.filters.max_disparity_px};
    r.matching = MatchFeaturesInBand(r.left, r.right, band, options.match);
  } else {
    r.matching = MatchFeatures(r.left, r.right, options.match);
  }
  r.outlier_rule = ApplyOutlierRule(r.matching.matches, r.left.keypoints, r.right.keypoints,
                                    options.outlier_rule);
  r.timings.match_ms = t_match.ElapsedMs();

  StageTimer t_filter;
  std::vector<cv::Point2d> left_px, right_px;
  std::vector<double> match_scale_px;  // of both keypoints, for the vertical alignment's weights
  for (size_t i = 0; i < r.matching.matches.size(); ++i) {
    if (!r.outlier_rule.keep[i]) continue;
    const cv::DMatch& m = r.matching.matches[i];
    r.filtered_match.push_back(static_cast<int>(i));
    left_px.emplace_back(r.left.keypoints[m.queryIdx].pt);
    right_px.emplace_back(r.right.keypoints[m.trainIdx].pt);
    match_scale_px.push_back(
        std::hypot(r.left.keypoints[m.queryIdx].size, r.right.keypoints[m.trainIdx].size));
  }
  if (calibration == nullptr) {
    r.filters = FilterMatchesUncalibrated(left_px, right_px, options.filters);
    r.timings.filter_ms = t_filter.ElapsedMs();
    r.status = r.filters.num_kept() > 0 ? PairStatus::kUncalibrated : PairStatus::kNoMatches;
    return r;
  }
  // Spline coefficients only for a pair the sub-pixel stage samples with cubic_bspline.
  const bool splines =
      options.filters.subpixel.interpolation == SubpixelInterpolation::kCubicBSpline;
  std::optional<PairRectifier> own_rectifier;
  if (options.filters.subpixel.enabled && rectifier == nullptr) {
    rectifier = &own_rectifier.emplace(*rig);
  }
  RectifiedPair rectified;
  if (options.filters.subpixel.enabled) {
    rectified = rectifier->Rectify(left_gray, right_gray, splines);
  }
  const VerticalAlignmentOptions& alignment = options.rectification.vertical_alignment;
  if (alignment.enabled) {
    const std::vector<cv::Point2d> right_rect = rig->RightToRectified(right_px);
    const std::vector<cv::Point2d> left_rect = rig->LeftToRectified(left_px);
    r.vertical_alignment =
        EstimateVerticalAlignment(left_rect, right_rect, match_scale_px, alignment);
    if (r.vertical_alignment.applied()) {
      // From here on the right points are where the corrected right image has them, so the
      // filters, the refinement and the triangulation all see rows that agree.
      const RowOffset& offset = r.vertical_alignment.row_offset;
      right_px = rig->RectifiedToRight(AlignRightRectified(offset, right_rect));
      if (options.filters.subpixel.enabled) rectifier->AlignRight(&rectified, right_gray, offset);
    }
  }
  r.filters = FilterMatches(*rig, left_px, right_px, options.filters,
                            options.filters.subpixel.enabled ? &rectified : nullptr);
  r.timings.filter_ms = t_filter.ElapsedMs();

  std::vector<double> seed_disparity;  // refined, of each kept match: propagation's seeds
  for (int k : r.filters.kept_indices()) {
    r.triangulated_match.push_back(r.filtered_match[k]);
    r.left_px.push_back(r.filters.left_px[k]);
    r.right_px.push_back(r.filters.right_px[k]);
    if (options.filters.subpixel.enabled)
      seed_disparity.push_back(r.filters.subpixel[k].disparity_px);
  }

  if (options.propagation.enabled && options.filters.subpixel.enabled) {
    StageTimer t_prop;
    // The corners come from the enhanced left image (many more in haze); they are matched on the
    // enhanced pair or on the sub-pixel stage's images (propagation.match_on_enhanced).
    RectifiedPair enhanced;
    const bool need_enhanced = options.propagation.on_enhanced &&
                               !options.filters.subpixel.on_enhanced && !left_enhanced.empty();
    if (need_enhanced) {
      // Only its left image is used (for corners) unless the matching runs on it too.
      const bool enhanced_splines = splines && options.propagation.match_on_enhanced;
      enhanced = rectifier->Rectify(left_enhanced, right_enhanced, enhanced_splines);
      if (r.vertical_alignment.applied() && options.propagation.match_on_enhanced) {
        rectifier->AlignRight(&enhanced, right_enhanced, r.vertical_alignment.row_offset);
      }
    }
    const RectifiedPair& match_on =
        need_enhanced && options.propagation.match_on_enhanced ? enhanced : rectified;
    r.propagation = PropagateMatches(match_on, rig->LeftToRectified(r.left_px), seed_disparity,
                                     options.propagation, options.filters.subpixel,
                                     need_enhanced ? enhanced.left : cv::Mat());
    std::vector<cv::Point2d> left_rect, right_rect;
    for (const PropagatedMatch& m : r.propagation.matches) {
      left_rect.push_back(m.left_rect);
      right_rect.emplace_back(m.left_rect.x - m.disparity_px, m.left_rect.y + m.vertical_offset_px);
    }
    for (const cv::Point2d& p : rig->RectifiedToLeft(left_rect)) r.left_px.push_back(p);
    for (const cv::Point2d& p : rig->RectifiedToRight(right_rect)) r.right_px.push_back(p);
    r.triangulated_match.resize(r.left_px.size(), -1);
    r.timings.propagate_ms = t_prop.ElapsedMs();
  }

  if (options.plane_smoothing.enabled && options.filters.subpixel.enabled) {
    StageTimer t_smooth;
    // In rectified pixels, where disparity is along rows; only the right points it changes move.
    const std::vector<cv::Point2d> left_rect = rig->LeftToRectified(r.left_px);
    std::vector<cv::Point2d> right_rect = rig->RightToRectified(r.right_px);
    std::vector<double> disparity(left_rect.size());
    for (size_t i = 0; i < left_rect.size(); ++i) disparity[i] = left_rect[i].x - right_rect[i].x;
    r.plane_smoothing = SmoothDisparityPlanes(left_rect, disparity, options.plane_smoothing);
    std::vector<size_t> moved;
    std::vector<cv::Point2d> moved_rect;
    for (size_t i = 0; i < left_rect.size(); ++i) {
      if (r.plane_smoothing.status[i] != SmoothingStatus::kSmoothed) continue;
      moved.push_back(i);
      moved_rect.emplace_back(left_rect[i].x - r.plane_smoothing.disparity_px[i], right_rect[i].y);
    }
    const std::vector<cv::Point2d> moved_px = rig->RectifiedToRight(moved_rect);
    for (size_t k = 0; k < moved.size(); ++k) r.right_px[moved[k]] = moved_px[k];
    r.timings.smooth_ms = t_smooth.ElapsedMs();
  }

  StageTimer t_tri;
  r.triangulation = Triangulate(*rig, r.left_px, r.right_px, options.triangulate);
  r.colors.reserve(r.left_px.size());
  for (const cv::Point2d& p : r.left_px) r.colors.push_back(ColorAt(left, p));
  r.timings.triangulate_ms = t_tri.ElapsedMs();

  StageTimer t_mesh;
  if (r.num_valid_points() >= 3)
    r.mesh = BuildDelaunaySurface(r.left_px, r.triangulation, options.mesh);
  r.timings.mesh_ms = t_mesh.ElapsedMs();

  if (r.left_px.empty()) {
    r.status = PairStatus::kNoMatches;
  } else {
    r.status = r.num_valid_points() > 0 ? PairStatus::kOk : PairStatus::kNoValidPoints;
  }
  return r;
}

}  // namespace reefmesh
