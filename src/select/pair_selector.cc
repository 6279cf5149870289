#include "select/pair_selector.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <optional>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {

double MeanAbsDifference(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_L1) / static_cast<double>(a.total());
}

double Ratio(double score, double level) {
  if (level > 0) return score / level;
  return score > 0 ? 1.0 : 0.0;
}

cv::Size FlowWindow(const SelectOptions& o) { return {o.flow_window_px, o.flow_window_px}; }

void ValidateImage(const cv::Mat& image, const char* name, int64_t left_frame) {
  if (image.empty() || image.type() != CV_8UC1) {
    throw InputError("select: frame " + std::to_string(left_frame) + ": " + name +
                     " must be a non-empty CV_8UC1 image");
  }
}

// Displacement of the image centre from `from` to `to` (similarity fitted to tracked corners);
// empty when too few corners track or too few of them agree with the fit.
std::optional<cv::Point2d> CentreMotion(const cv::Mat& from, const cv::Mat& to,
                                        const SelectOptions& o) {
  std::vector<cv::Point2f> corners, forward, backward;
  cv::goodFeaturesToTrack(from, corners, o.max_track_points, o.corner_quality,
                          o.corner_min_distance_px);
  if (static_cast<int>(corners.size()) < o.min_tracked_points) return std::nullopt;
  std::vector<uchar> status_forward, status_backward;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(from, to, corners, forward, status_forward, error, FlowWindow(o),
                           o.flow_pyramid_levels);
  cv::calcOpticalFlowPyrLK(to, from, forward, backward, status_backward, error, FlowWindow(o),
                           o.flow_pyramid_levels);
  std::vector<cv::Point2f> a, b;
  for (size_t i = 0; i < corners.size(); ++i) {
    if (status_forward[i] && status_backward[i] &&
        cv::norm(backward[i] - corners[i]) <= o.forward_backward_px) {
      a.push_back(corners[i]);
      b.push_back(forward[i]);
    }
  }
  if (static_cast<int>(a.size()) < o.min_tracked_points) return std::nullopt;
  std::vector<uchar> inliers;
  const cv::Mat m = cv::estimateAffinePartial2D(a, b, inliers, cv::RANSAC, o.ransac_threshold_px);
  const int inlier_count = cv::countNonZero(inliers);
  if (m.empty() || inlier_count < o.min_tracked_points ||
      inlier_count < o.motion_min_inlier_fraction * static_cast<double>(a.size())) {
    return std::nullopt;
  }
  const double cx = from.cols / 2.0, cy = from.rows / 2.0;
  return cv::Point2d(m.at<double>(0, 0) * cx + m.at<double>(0, 1) * cy + m.at<double>(0, 2) - cx,
                     m.at<double>(1, 0) * cx + m.at<double>(1, 1) * cy + m.at<double>(1, 2) - cy);
}

double Median(std::vector<double> v) {
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

// Per-axis median of image motions.
cv::Point2d MedianMotion(const std::deque<cv::Point2d>& motions) {
  std::vector<double> xs, ys;
  for (const cv::Point2d& m : motions) {
    xs.push_back(m.x);
    ys.push_back(m.y);
  }
  return {Median(xs), Median(ys)};
}

// Whether every motion lies within `max_px` of their median.
bool Agree(const std::deque<cv::Point2d>& motions, double max_px) {
  const cv::Point2d reference = MedianMotion(motions);
  return std::all_of(motions.begin(), motions.end(),
                     [&](const cv::Point2d& m) { return cv::norm(m - reference) <= max_px; });
}

}  // namespace

Status SelectOptions::Check() const {
  Status s = FirstError({
      CheckRange("analysis_width_px", analysis_width_px, 16, 8192),
      CheckRange("target_overlap", target_overlap, 0.0, 1.0),
      CheckRange("window_overlap_margin", window_overlap_margin, 0.0, 1.0),
      CheckAtLeast("max_window_frames", max_window_frames, 1),
      CheckRange("blur_ratio", blur_ratio, 0.0, 1.0),
      CheckPositive("running_level_s", running_level_s),
      CheckRange("blurred_level_weight", blurred_level_weight, 0.0, 1.0),
      CheckRange("black_level", black_level, 0.0, 255.0),
      CheckRange("frozen_diff", frozen_diff, 0.0, 255.0),
      CheckAtLeast("max_track_points", max_track_points, 4),
      CheckRange("corner_quality", corner_quality, 1e-6, 1.0),
      CheckRange("corner_min_distance_px", corner_min_distance_px, 0.0, 1000.0),
      CheckRange("flow_window_px", flow_window_px, 3, 255),
      CheckRange("flow_pyramid_levels", flow_pyramid_levels, 0, 8),
      CheckPositive("forward_backward_px", forward_backward_px),
      CheckPositive("ransac_threshold_px", ransac_threshold_px),
      CheckAtLeast("min_tracked_points", min_tracked_points, 4),
      CheckRange("max_motion_jerk_px_per_s", max_motion_jerk_px_per_s, -1.0, 100000.0),
      CheckRange("motion_reference_frames", motion_reference_frames, 2, 10000),
      CheckRange("motion_min_reference_frames", motion_min_reference_frames, 1, 10000),
      CheckRange("motion_settle_frames", motion_settle_frames, 1, 10000),
      CheckRange("motion_settle_max_frames", motion_settle_max_frames, 0, 100000),
      CheckRange("motion_change_frames", motion_change_frames, 0, 10000),
      CheckRange("motion_min_inlier_fraction", motion_min_inlier_fraction, 0.0, 1.0),
      CheckRange("blur_guard_frames", blur_guard_frames, 0, 1000),
  });
  if (!s.ok()) return s;
  if (!(target_overlap - window_overlap_margin > 0) ||
      !(target_overlap + window_overlap_margin <= 1)) {
    return Status::Invalid("window_overlap_margin = " + FormatValue(window_overlap_margin) +
                           ": target_overlap +- margin must lie in (0, 1] (target_overlap = " +
                           FormatValue(target_overlap) + ")");
  }
  if (laplacian_ksize != 1 && laplacian_ksize != 3 && laplacian_ksize != 5 &&
      laplacian_ksize != 7) {
    return Status::Invalid("laplacian_ksize = " + FormatValue(laplacian_ksize) +
                           ": must be 1, 3, 5 or 7");
  }
  if (flow_window_px % 2 == 0) {
    return Status::Invalid("flow_window_px = " + FormatValue(flow_window_px) + ": must be odd");
  }
  if (motion_min_reference_frames > motion_reference_frames) {
    return Status::Invalid(
        "motion_min_reference_frames = " + FormatValue(motion_min_reference_frames) +
        ": must be <= motion_reference_frames (" + FormatValue(motion_reference_frames) + ")");
  }
  if (motion_change_frames > motion_reference_frames) {
    return Status::Invalid("motion_change_frames = " + FormatValue(motion_change_frames) +
                           ": must be <= motion_reference_frames (" +
                           FormatValue(motion_reference_frames) + ")");
  }
  if (motion_settle_frames > motion_reference_frames) {
    return Status::Invalid("motion_settle_frames = " + FormatValue(motion_settle_frames) +
                           ": must be <= motion_reference_frames (" +
                           FormatValue(motion_reference_frames) + ")");
  }
  if (blur_guard_frames >= max_window_frames) {
    return Status::Invalid("blur_guard_frames = " + FormatValue(blur_guard_frames) +
                           ": must be < max_window_frames (" + FormatValue(max_window_frames) +
                           "), the frames the caller buffers");
  }
  if (min_tracked_points > max_track_points) {
    return Status::Invalid("min_tracked_points = " + FormatValue(min_tracked_points) +
                           ": must be <= max_track_points (" + FormatValue(max_track_points) + ")");
  }
  return Status::Ok();
}

cv::Mat PrepareAnalysisImage(const cv::Mat& bgr_or_gray, const SelectOptions& options) {
  if (bgr_or_gray.empty() || bgr_or_gray.depth() != CV_8U) {
    throw InputError("select: analysis input must be a non-empty 8-bit image");
  }
  cv::Mat gray;
  switch (bgr_or_gray.channels()) {
    case 1:
      gray = bgr_or_gray;
      break;
    case 3:
      cv::cvtColor(bgr_or_gray, gray, cv::COLOR_BGR2GRAY);
      break;
    case 4:
      cv::cvtColor(bgr_or_gray, gray, cv::COLOR_BGRA2GRAY);
      break;
    default:
      throw InputError("select: analysis input must have 1, 3 or 4 channels, not " +
                       std::to_string(bgr_or_gray.channels()));
  }
  const int width = options.analysis_width_px;
  const int height = std::max(
      1, static_cast<int>(std::lround(static_cast<double>(gray.rows) * width / gray.cols)));
  if (gray.cols == width && gray.rows == height) return gray.clone();
  cv::Mat small;
  // Area averaging when shrinking avoids aliasing, which would read as sharpness.
  cv::resize(gray, small, cv::Size(width, height), 0, 0,
             width < gray.cols ? cv::INTER_AREA : cv::INTER_LINEAR);
  return small;
}

double LaplacianVariance(const cv::Mat& gray, int laplacian_ksize) {
  cv::Mat laplacian;
  cv::Laplacian(gray, laplacian, CV_64F, laplacian_ksize);
  cv::Scalar mean, stddev;
  cv::meanStdDev(laplacian, mean, stddev);
  return stddev[0] * stddev[0];
}

double WarpedRectangleOverlap(const cv::Matx33d& a_to_b, cv::Size size) {
  const double w = size.width, h = size.height;
  if (!(w > 0 && h > 0)) return 0;
  const cv::Vec3d corners[4] = {{0, 0, 1}, {w, 0, 1}, {w, h, 1}, {0, h, 1}};
  std::vector<cv::Point2f> quad;
  for (const cv::Vec3d& c : corners) {
    const cv::Vec3d p = a_to_b * c;
    if (!(p[2] > 0) || !std::isfinite(p[0] / p[2]) || !std::isfinite(p[1] / p[2])) return 0;
    quad.emplace_back(static_cast<float>(p[0] / p[2]), static_cast<float>(p[1] / p[2]));
  }
  if (!cv::isContourConvex(quad)) return 0;
  // intersectConvexConvex wants both polygons with the same orientation.
  if (cv::contourArea(quad, true) < 0) std::reverse(quad.begin(), quad.end());
  std::vector<cv::Point2f> rect = {{0, 0},
                                   {static_cast<float>(w), 0},
                                   {static_cast<float>(w), static_cast<float>(h)},
                                   {0, static_cast<float>(h)}};
  if (cv::contourArea(rect, true) < 0) std::reverse(rect.begin(), rect.end());
  std::vector<cv::Point2f> intersection;
  const double area = cv::intersectConvexConvex(quad, rect, intersection, true);
  return std::clamp(area / (w * h), 0.0, 1.0);
}

nlohmann::json SelectStats::ToJson() const {
  nlohmann::json j;
  j["frames"] = frames;
  j["blurred"] = blurred;
  j["black"] = black;
  j["frozen"] = frozen;
  j["jerky"] = jerky;
  j["guarded"] = guarded;
  j["selected"] = selected;
  j["tracking_losses"] = tracking_losses;
  nlohmann::json list = nlohmann::json::array();
  for (const Stretch& s : stretches) {
    list.push_back({{"first_frame", s.first_frame},
                    {"last_frame", s.last_frame},
                    {"flag", EnumToString(s.flag)}});
  }
  j["stretches"] = list;
  return j;
}

PairSelector::PairSelector(const SelectOptions& options) : options_(options) {
  options_.Check().WithPrefix("select.").ThrowIfInvalid();
}

void PairSelector::UpdateLevel(double* level, double sharpness, double dt_s, bool blurred) const {
  double rate = 1.0 - std::exp(-std::max(dt_s, 0.0) / options_.running_level_s);
  if (blurred) rate *= options_.blurred_level_weight;
  // Geometric averaging: sharpness varies multiplicatively with contrast and scene texture.
  const double floor = 1e-9;
  *level = std::exp((1 - rate) * std::log(std::max(*level, floor)) +
                    rate * std::log(std::max(sharpness, floor)));
}

FrameFlag PairSelector::Classify(const FrameObservation& obs, Selection* scores) {
  scores->left_frame = obs.left_frame;
  scores->time_s = obs.time_s;
  scores->sharpness_left = LaplacianVariance(obs.left_small, options_.laplacian_ksize);
  scores->sharpness_right = LaplacianVariance(obs.right_small, options_.laplacian_ksize);
  const double mean_left = cv::mean(obs.left_small)[0];
  const double mean_right = cv::mean(obs.right_small)[0];
  if (mean_left < options_.black_level || mean_right < options_.black_level) {
    return FrameFlag::kBlack;
  }
  if (have_previous_ &&
      (MeanAbsDifference(obs.left_small, previous_left_) < options_.frozen_diff ||
       MeanAbsDifference(obs.right_small, previous_right_) < options_.frozen_diff)) {
    return FrameFlag::kFrozen;
  }
  if (!level_initialised_) {
    level_initialised_ = true;
    level_left_ = scores->sharpness_left;
    level_right_ = scores->sharpness_right;
    level_time_s_ = obs.time_s;
  }
  scores->relative_sharpness = std::min(Ratio(scores->sharpness_left, level_left_),
                                        Ratio(scores->sharpness_right, level_right_));
  const bool blurred = scores->relative_sharpness < options_.blur_ratio;
  const double dt_s = obs.time_s - level_time_s_;
  UpdateLevel(&level_left_, scores->sharpness_left, dt_s, blurred);
  UpdateLevel(&level_right_, scores->sharpness_right, dt_s, blurred);
  level_time_s_ = std::max(level_time_s_, obs.time_s);
  return blurred ? FrameFlag::kBlurred : FrameFlag::kOk;
}

void PairSelector::UpdateStretches(int64_t left_frame, FrameFlag flag) {
  ++stats_.frames;
  if (flag == FrameFlag::kOk) return;
  if (flag == FrameFlag::kBlurred) ++stats_.blurred;
  if (flag == FrameFlag::kBlack) ++stats_.black;
  if (flag == FrameFlag::kFrozen) ++stats_.frozen;
  // Consecutive pushes count as consecutive frames even if the caller skips frame numbers.
  if (stats_.frames > 1 && last_flag_ == flag && !stats_.stretches.empty()) {
    stats_.stretches.back().last_frame = left_frame;
  } else {
    stats_.stretches.push_back({left_frame, left_frame, flag});
  }
}

bool PairSelector::UpdateMotion(const FrameObservation& obs) {
  if (options_.max_motion_jerk_px_per_s <= 0) return false;
  bool jerk = false;
  if (!have_motion_start_) {
    have_motion_start_ = true;
    motion_start_frame_ = obs.left_frame;
    motion_start_time_s_ = obs.time_s;
  }
  if (have_motion_image_) {
    // Motion per frame (frozen frames in between repeat the image before them: divide by the
    // frames elapsed), judged against the threshold times the mean frame interval so far: per
    // frame, as variable-frame-rate timestamps jitter.
    const int64_t gap = obs.left_frame - motion_frame_;
    const double frame_interval_s = (obs.time_s - motion_start_time_s_) /
                                    static_cast<double>(obs.left_frame - motion_start_frame_);
    const double max_jerk_px = options_.max_motion_jerk_px_per_s * frame_interval_s;
    const std::optional<cv::Point2d> d = CentreMotion(motion_image_, obs.left_small, options_);
    if (d && gap > 0 && frame_interval_s > 0) {
      const cv::Point2d v = *d / static_cast<double>(gap);
      if (!motion_settled_) {
        // Settling: the last motions only, no verdict, until they agree with their median.
        recent_motion_.push_back(v);
        settle_frames_.push_back(motion_frame_);  // the motion starts there
        const size_t settle = static_cast<size_t>(options_.motion_settle_frames);
        while (recent_motion_.size() > settle) {
          recent_motion_.pop_front();
          settle_frames_.pop_front();
        }
        if (recent_motion_.size() == settle) {
          motion_settled_ = Agree(recent_motion_, max_jerk_px);
          if (!motion_settled_) settle_disagreed_ = true;
          // After a shake, its last frame (where the agreeing motions start) was still moving:
          // the blur guard keeps the first pair off it, as it would around a flagged frame.
          settled_from_frame_ =
              settle_frames_.front() + (settle_disagreed_ ? options_.blur_guard_frames + 1 : 0);
        }
      } else {
        if (recent_motion_.size() >= static_cast<size_t>(options_.motion_min_reference_frames)) {
          jerk = cv::norm(v - MedianMotion(recent_motion_)) > max_jerk_px;
        }
        const size_t change = static_cast<size_t>(options_.motion_change_frames);
        if (change > 0) {
          latest_motion_.push_back(v);
          if (latest_motion_.size() > change) latest_motion_.pop_front();
          // A new steady motion that the old reference calls jerky: judge against it instead.
          if (jerk && latest_motion_.size() == change && Agree(latest_motion_, max_jerk_px)) {
            recent_motion_.assign(latest_motion_.begin(), latest_motion_.end() - 1);
            jerk_motion_.clear();
            jerk = false;  // v joins the new reference below
          }
        }
        // A shake's motions stay out of the reference, lest a long one drag the median along,
        // unless they last half a reference: then the motion has changed for good (a turn), and
        // they become the reference.
        if (jerk) {
          jerk_motion_.push_back(v);
          if (2 * jerk_motion_.size() >= static_cast<size_t>(options_.motion_reference_frames)) {
            recent_motion_ = std::move(jerk_motion_);
            jerk_motion_.clear();
          }
        } else {
          jerk_motion_.clear();
          recent_motion_.push_back(v);
        }
        while (static_cast<int>(recent_motion_.size()) > options_.motion_reference_frames) {
          recent_motion_.pop_front();
        }
      }
    }
  }
  if (!motion_settled_ && ++motion_frames_ >= options_.motion_settle_max_frames) {
    motion_settled_ = true;  // no agreement in time: judge against the last motions anyway
    settled_from_frame_ = obs.left_frame;
  }
  motion_image_ = obs.left_small.clone();
  motion_frame_ = obs.left_frame;
  have_motion_image_ = true;
  return jerk;
}

void PairSelector::GuardBefore(int64_t left_frame) {
  bool candidate_guarded = false;
  for (Buffered& b : buffer_) {
    if (b.left_frame < left_frame - options_.blur_guard_frames || !b.good) continue;
    b.good = false;
    ++stats_.guarded;
    if (have_candidate_ && b.left_frame == best_candidate_.left_frame) candidate_guarded = true;
  }
  if (have_pending_ && pending_.left_frame >= left_frame - options_.blur_guard_frames) {
    have_pending_ = false;
  }
  if (!candidate_guarded) return;
  // Same rule as in Push: the sharpest good frame of the window, the earliest on ties.
  have_candidate_ = false;
  for (const Buffered& b : buffer_) {
    if (b.window != window_id_ || !b.good || b.overlap < 0) continue;
    if (!have_candidate_ || b.candidate.relative_sharpness > best_candidate_.relative_sharpness) {
      have_candidate_ = true;
      best_candidate_ = b.candidate;
      best_candidate_overlap_ = b.overlap;
    }
  }
}

bool PairSelector::SeedTracker(const cv::Mat& image) {
  reference_points_.clear();
  cv::goodFeaturesToTrack(image, reference_points_, options_.max_track_points,
                          options_.corner_quality, options_.corner_min_distance_px);
  current_points_ = reference_points_;
  tracked_image_ = image;
  cv::buildOpticalFlowPyramid(image, tracked_pyramid_, FlowWindow(options_),
                              options_.flow_pyramid_levels);
  tracker_active_ = static_cast<int>(reference_points_.size()) >= options_.min_tracked_points;
  return tracker_active_;
}

bool PairSelector::TrackInto(const cv::Mat& image) {
  if (!tracker_active_) return false;
  const cv::Size window = FlowWindow(options_);
  std::vector<cv::Mat> pyramid;
  cv::buildOpticalFlowPyramid(image, pyramid, window, options_.flow_pyramid_levels);
  std::vector<cv::Point2f> forward, backward;
  std::vector<uchar> status_forward, status_backward;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(tracked_pyramid_, pyramid, current_points_, forward, status_forward,
                           error, window, options_.flow_pyramid_levels);
  cv::calcOpticalFlowPyrLK(pyramid, tracked_pyramid_, forward, backward, status_backward, error,
                           window, options_.flow_pyramid_levels);
  const cv::Rect2f bounds(0, 0, static_cast<float>(image.cols), static_cast<float>(image.rows));
  size_t kept = 0;
  for (size_t i = 0; i < current_points_.size(); ++i) {
    const bool ok = status_forward[i] && status_backward[i] && bounds.contains(forward[i]) &&
                    cv::norm(backward[i] - current_points_[i]) <= options_.forward_backward_px;
    if (!ok) continue;
    reference_points_[kept] = reference_points_[i];
    current_points_[kept] = forward[i];
    ++kept;
  }
  reference_points_.resize(kept);
  current_points_.resize(kept);
  tracked_image_ = image;
  tracked_pyramid_ = std::move(pyramid);
  tracker_active_ = static_cast<int>(kept) >= options_.min_tracked_points;
  return tracker_active_;
}

double PairSelector::EstimateOverlap() {
  if (!tracker_active_) return -1;
  std::vector<uchar> inliers;
  cv::Matx33d reference_to_current = cv::Matx33d::eye();
  if (options_.motion_model == MotionModel::kSimilarity) {
    const cv::Mat m = cv::estimateAffinePartial2D(reference_points_, current_points_, inliers,
                                                  cv::RANSAC, options_.ransac_threshold_px);
    if (m.empty()) return -1;
    for (int r = 0; r < 2; ++r) {
      for (int c = 0; c < 3; ++c) reference_to_current(r, c) = m.at<double>(r, c);
    }
  } else {
    const cv::Mat m = cv::findHomography(reference_points_, current_points_, cv::RANSAC,
                                         options_.ransac_threshold_px, inliers);
    if (m.empty()) return -1;
    reference_to_current = cv::Matx33d(m);
  }
  // Drop outliers (fish, particles, tracking slips) so they do not vote again.
  size_t kept = 0;
  for (size_t i = 0; i < inliers.size(); ++i) {
    if (!inliers[i]) continue;
    reference_points_[kept] = reference_points_[i];
    current_points_[kept] = current_points_[i];
    ++kept;
  }
  reference_points_.resize(kept);
  current_points_.resize(kept);
  if (static_cast<int>(kept) < options_.min_tracked_points) {
    tracker_active_ = false;
    return -1;
  }
  return WarpedRectangleOverlap(reference_to_current, tracked_image_.size());
}

size_t PairSelector::ReseedFromBuffered(size_t index, int64_t judge_from_frame) {
  if (!SeedTracker(buffer_[index].left_small)) return index;
  for (size_t j = index + 1; j < buffer_.size(); ++j) {
    if (!buffer_[j].trackable) continue;
    if (!TrackInto(buffer_[j].left_small)) return j;
    // Lost as Push judges a live frame: the motion fit fails.
    if (buffer_[j].left_frame >= judge_from_frame && EstimateOverlap() < 0) return j;
  }
  return buffer_.size();
}

Selection PairSelector::Select(const Selection& candidate, double overlap, bool after_loss) {
  Selection s = candidate;
  s.after_tracking_loss = after_loss;
  if (after_loss) {
    s.overlap_prev = 0;
  } else {
    s.overlap_prev = stats_.selected == 0 ? 1.0 : std::max(overlap, 0.0);
  }
  ++stats_.selected;
  window_open_ = false;
  window_frames_ = 0;
  have_candidate_ = false;
  return s;
}

void PairSelector::TrackFrom(int64_t left_frame, bool judge_after_guard) {
  state_ = State::kTracking;
  // A window's selection is decided when the window closes, and its buffered frames only carry
  // the corners along, as before. A pending one is decided blur_guard_frames after its frame
  // unless it waited for the motion cue (the first pair); the frames that came during that wait
  // are judged as live ones, and a loss among them restarts at a buffered frame, as it would
  // have live: the wait does not move the next pair.
  const int64_t live_from = judge_after_guard ? left_frame + options_.blur_guard_frames + 1
                                              : std::numeric_limits<int64_t>::max();
  size_t lost_at = buffer_.size();
  for (size_t i = 0; i < buffer_.size(); ++i) {
    if (buffer_[i].left_frame == left_frame) {
      lost_at = ReseedFromBuffered(i, live_from);
      break;
    }
  }
  if (lost_at < buffer_.size() || !tracker_active_) {
    tracker_active_ = false;
    // Too little texture to track from it, or lost in the buffered frames: the next good frame
    // restarts.
    ++stats_.tracking_losses;
    state_ = State::kSelectNextGood;
    next_after_loss_ = true;
    for (size_t j = lost_at; j < buffer_.size(); ++j) {
      if (buffer_[j].good && buffer_[j].left_frame >= live_from) {
        SetPending(buffer_[j].candidate, -1, /*after_loss=*/true);
        break;
      }
    }
  }
}

std::vector<Selection> PairSelector::CloseWindow() {
  std::vector<Selection> out;
  window_open_ = false;
  window_frames_ = 0;
  if (!have_candidate_) {
    // Nothing good in the window: take the next good frame, whatever its overlap.
    state_ = State::kSelectNextGood;
    return out;
  }
  const Selection candidate = best_candidate_;
  out.push_back(Select(candidate, best_candidate_overlap_, false));
  TrackFrom(candidate.left_frame, /*judge_after_guard=*/false);
  return out;
}

std::vector<Selection> PairSelector::Push(const FrameObservation& obs) {
  ValidateImage(obs.left_small, "left_small", obs.left_frame);
  ValidateImage(obs.right_small, "right_small", obs.left_frame);
  if (obs.left_small.size() != obs.right_small.size()) {
    throw InputError("select: frame " + std::to_string(obs.left_frame) +
                     ": left_small and right_small differ in size");
  }
  if (have_previous_ && obs.left_small.size() != image_size_) {
    throw InputError("select: frame " + std::to_string(obs.left_frame) +
                     ": analysis image size changed during the stream");
  }
  if (have_previous_ && obs.left_frame <= previous_frame_) {
    throw InputError("select: frame " + std::to_string(obs.left_frame) + " pushed after frame " +
                     std::to_string(previous_frame_) +
                     " (frames must be pushed in increasing order)");
  }
  if (!std::isfinite(obs.time_s)) {
    throw InputError("select: frame " + std::to_string(obs.left_frame) + ": time_s is not finite");
  }

  Selection scores;
  FrameFlag flag = Classify(obs, &scores);
  const bool trackable = flag == FrameFlag::kOk || flag == FrameFlag::kBlurred;
  if (trackable && UpdateMotion(obs) && flag == FrameFlag::kOk) {
    flag = FrameFlag::kBlurred;
    ++stats_.jerky;
  }
  if (flag == FrameFlag::kBlurred) {
    GuardBefore(obs.left_frame);
    have_blurred_ = true;
    last_blurred_frame_ = obs.left_frame;
  }
  const bool guarded = flag == FrameFlag::kOk && have_blurred_ &&
                       obs.left_frame - last_blurred_frame_ <= options_.blur_guard_frames;
  if (guarded) ++stats_.guarded;
  UpdateStretches(obs.left_frame, flag);
  last_flag_ = flag;
  have_previous_ = true;
  previous_frame_ = obs.left_frame;
  previous_time_s_ = obs.time_s;
  image_size_ = obs.left_small.size();
  previous_left_ = obs.left_small.clone();
  previous_right_ = obs.right_small.clone();

  const bool good = flag == FrameFlag::kOk && !guarded;
  Buffered entry;
  entry.left_frame = obs.left_frame;
  entry.time_s = obs.time_s;
  entry.left_small = previous_left_;
  entry.trackable = trackable;
  entry.candidate = scores;
  entry.good = good;
  buffer_.push_back(entry);
  while (static_cast<int>(buffer_.size()) > options_.max_window_frames) buffer_.pop_front();

  // Overlap of this frame with the last selection: known, or unknown because the frame cannot
  // be tracked (black, frozen), or lost.
  double overlap = -1;
  bool lost = false;
  if (tracker_active_ && trackable) {
    if (TrackInto(buffer_.back().left_small)) overlap = EstimateOverlap();
    lost = overlap < 0;
    if (lost) ++stats_.tracking_losses;
  }
  last_overlap_ = overlap;

  std::vector<Selection> out;
  if (state_ == State::kTracking) {
    if (lost) {
      if (have_candidate_) {
        out = CloseWindow();
      } else {
        window_open_ = false;
        window_frames_ = 0;
        state_ = State::kSelectNextGood;
        next_after_loss_ = true;
      }
    } else {
      const double upper = options_.target_overlap + options_.window_overlap_margin;
      const double lower = options_.target_overlap - options_.window_overlap_margin;
      if (overlap >= 0 && !window_open_ && overlap <= upper) {
        window_open_ = true;
        window_frames_ = 0;
        have_candidate_ = false;
        ++window_id_;
      }
      if (window_open_) {
        ++window_frames_;
        buffer_.back().window = window_id_;
        buffer_.back().overlap = overlap;
        if (overlap >= 0 && overlap < lower) {
          out = CloseWindow();
        } else {
          if (good && overlap >= 0 &&
              (!have_candidate_ ||
               scores.relative_sharpness > best_candidate_.relative_sharpness)) {
            have_candidate_ = true;
            best_candidate_ = scores;
            best_candidate_overlap_ = overlap;
          }
          if (window_frames_ >= options_.max_window_frames) out = CloseWindow();
        }
      }
    }
  }
  // Entered above or before: the next good frame is selected once blur_guard_frames more frames
  // have come without a blurred one (GuardBefore drops it otherwise).
  if (state_ == State::kSelectNextGood && out.empty()) {
    // The first pair waits until the motion cue can tell a shake from the dive's motion.
    const bool cue_off = options_.max_motion_jerk_px_per_s <= 0;
    if (stats_.selected == 0 && !have_pending_ && motion_settled_ && !cue_off) {
      // The first good frame of the agreeing motions, which may be some frames back.
      for (const Buffered& b : buffer_) {
        if (b.good && b.left_frame >= settled_from_frame_) {
          SetPending(b.candidate, b.overlap, /*after_loss=*/false);
          break;
        }
      }
    }
    if (!have_pending_ && good && (stats_.selected > 0 || motion_settled_ || cue_off)) {
      SetPending(scores, overlap, next_after_loss_ || (stats_.selected > 0 && overlap < 0));
    }
  }
  // A pending frame (this one's, or a buffered one after a selection lost tracking) is selected
  // once blur_guard_frames frames have passed it without a blurred one.
  while (state_ == State::kSelectNextGood && have_pending_ &&
         obs.left_frame - pending_.left_frame >= options_.blur_guard_frames) {
    for (const Selection& s : SelectPending()) out.push_back(s);
  }
  return out;
}

void PairSelector::SetPending(const Selection& candidate, double overlap, bool after_loss) {
  have_pending_ = true;
  pending_ = candidate;
  pending_overlap_ = overlap;
  pending_after_loss_ = after_loss;
}

std::vector<Selection> PairSelector::SelectPending() {
  std::vector<Selection> out;
  have_pending_ = false;
  out.push_back(Select(pending_, pending_overlap_, pending_after_loss_));
  next_after_loss_ = false;
  TrackFrom(pending_.left_frame, /*judge_after_guard=*/true);
  return out;
}

std::vector<Selection> PairSelector::Finish() {
  std::vector<Selection> out;
  while (state_ == State::kSelectNextGood && have_pending_) {
    for (const Selection& s : SelectPending()) out.push_back(s);
  }
  if (!out.empty()) return out;
  if (stats_.selected == 0) {
    // The stream ended while the first pair waited for the motion cue: its sharpest good frame
    // still buffered.
    const Buffered* best = nullptr;
    for (const Buffered& b : buffer_) {
      if (b.good && (!best || b.candidate.relative_sharpness > best->candidate.relative_sharpness))
        best = &b;
    }
    if (best) out.push_back(Select(best->candidate, 1.0, false));
    return out;
  }
  if (state_ == State::kTracking && window_open_ && have_candidate_) {
    const Selection candidate = best_candidate_;
    out.push_back(Select(candidate, best_candidate_overlap_, false));
  }
  window_open_ = false;
  return out;
}

}  // namespace reefmesh
