#pragma once
// Streaming selection of stereo pairs from a dive: sharp frames whose left image overlaps the
// previously selected one by about target_overlap (see docs/select.md).
//
// Per frame: sharpness is the variance of the Laplacian of a small grey image, judged against a
// running level so that turbidity (uniformly low contrast) does not read as blur. Black, frozen
// and blurred frames are flagged and never selected. Motion since the last selected pair is
// tracked with pyramidal Lucas-Kanade on corners seeded on that pair's left image; a RANSAC
// similarity (or homography) maps its image rectangle into the current frame, and the overlap is
// the area of the intersection over the image area. A candidate window opens when the overlap
// falls to target + margin and closes below target - margin (or after max_window_frames
// frames); its sharpest good frame is selected.

#include <array>
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <span>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// How the motion of tracked corners from the selected frame to the current one is modelled.
enum class MotionModel { kSimilarity, kHomography };
constexpr std::array<EnumName<MotionModel>, 2> kMotionModelNames{{
    {MotionModel::kSimilarity, "similarity"},
    {MotionModel::kHomography, "homography"},
}};
constexpr std::span<const EnumName<MotionModel>> EnumNames(MotionModel) {
  return kMotionModelNames;
}

struct SelectOptions {
  // Frames are downscaled to this width (pixels) for scoring and tracking.
  int analysis_width_px = 320;
  // Select a new pair when the overlap with the last selected one drops to this fraction.
  double target_overlap = 0.7;
  // Candidates are gathered while the overlap is within target_overlap +- this margin.
  double window_overlap_margin = 0.1;
  // Bound on the candidate window in frames (the caller buffers this many frames).
  int max_window_frames = 30;
  // A frame is blurred when its sharpness is below this fraction of the running level.
  double blur_ratio = 0.5;
  // Time constant (seconds) of the running sharpness level; slow enough to ignore blur
  // stretches, fast enough to follow turbidity.
  double running_level_s = 3.0;
  // Fraction of the normal running-level update that a blurred frame applies (so a long blur
  // stretch pulls the level down only slowly, yet a lasting drop is followed eventually).
  double blurred_level_weight = 0.1;
  // Mean grey (0-255) of either camera below this: black frame.
  double black_level = 10;
  // Mean absolute grey difference to the previous frame, in either camera, below this: frozen.
  double frozen_diff = 0.5;
  // Aperture of the Laplacian used for sharpness (1 is the 3x3 four-neighbour kernel; 1|3|5|7).
  int laplacian_ksize = 1;
  // Motion model fitted to the tracked corners.
  MotionModel motion_model = MotionModel::kSimilarity;
  // Corners seeded on each selected left image for tracking.
  int max_track_points = 300;
  // Corner quality relative to the strongest corner (goodFeaturesToTrack qualityLevel).
  double corner_quality = 0.01;
  // Minimum distance between seeded corners, in analysis pixels.
  double corner_min_distance_px = 6;
  // Side of the Lucas-Kanade search window, in analysis pixels (odd).
  int flow_window_px = 21;
  // Pyramid levels of the Lucas-Kanade tracker above the base image.
  int flow_pyramid_levels = 3;
  // A corner is dropped when tracking it back lands farther than this (analysis pixels).
  double forward_backward_px = 1.0;
  // RANSAC inlier threshold of the motion fit, in analysis pixels.
  double ransac_threshold_px = 2.0;
  // Fewer tracked inlier corners than this: tracking is lost (overlap unknown).
  int min_tracked_points = 15;
  // Motion cue for the blur that sharpness misses when noise or marine snow, not the floor, set
  // it: a frame whose image velocity since the previous trackable frame departs from the median
  // velocity of the recent frames by more than this (analysis pixels per second) is blurred,
  // since blur length is image speed times exposure; <= 0 turns the cue off.
  double max_motion_jerk_px_per_s = 36;
  // Frames whose motion makes up that median...
  int motion_reference_frames = 30;
  // ...and how many of them it needs before the cue judges (a shake early in a dive).
  int motion_min_reference_frames = 5;
  // The cue starts judging once this many consecutive motions agree with their median within
  // the jerk threshold, and the first pair waits for that: a dive that starts in a shake would
  // otherwise make the shake its reference and take its first pair on a blurred instant (a slow
  // sway agrees with itself over 5 frames, not over 8).
  int motion_settle_frames = 8;
  // After this many trackable frames without agreement the cue judges against the last motions
  // anyway and the first pair is taken; 0: no wait (judging once motion_min_reference_frames
  // motions are in).
  int motion_settle_max_frames = 30;
  // The motion has changed for good (a turn, a new heading after a shake) when the last this
  // many motions, jerky or not, agree with their own median within the jerk threshold while the
  // reference disagrees: they become the reference. A shake's motions swing and never agree; 0:
  // only a run of jerky motions lasting half a reference switches it.
  int motion_change_frames = 8;
  // A motion fit with fewer RANSAC inliers than this fraction of the tracked corners gives no
  // verdict: in turbid water corners on noise and drifting snow disagree and the fit is unsure.
  double motion_min_inlier_fraction = 0.5;
  // Frames within this many frames of a blurred one, either side, are not selected: a shake's
  // first and last frames and its turning point move too little to be flagged themselves.
  int blur_guard_frames = 3;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("analysis_width_px", analysis_width_px);
    v("target_overlap", target_overlap);
    v("window_overlap_margin", window_overlap_margin);
    v("max_window_frames", max_window_frames);
    v("blur_ratio", blur_ratio);
    v("running_level_s", running_level_s);
    v("blurred_level_weight", blurred_level_weight);
    v("black_level", black_level);
    v("frozen_diff", frozen_diff);
    v("laplacian_ksize", laplacian_ksize);
    v("motion_model", motion_model);
    v("max_track_points", max_track_points);
    v("corner_quality", corner_quality);
    v("corner_min_distance_px", corner_min_distance_px);
    v("flow_window_px", flow_window_px);
    v("flow_pyramid_levels", flow_pyramid_levels);
    v("forward_backward_px", forward_backward_px);
    v("ransac_threshold_px", ransac_threshold_px);
    v("min_tracked_points", min_tracked_points);
    v("max_motion_jerk_px_per_s", max_motion_jerk_px_per_s);
    v("motion_reference_frames", motion_reference_frames);
    v("motion_min_reference_frames", motion_min_reference_frames);
    v("motion_settle_frames", motion_settle_frames);
    v("motion_settle_max_frames", motion_settle_max_frames);
    v("motion_change_frames", motion_change_frames);
    v("motion_min_inlier_fraction", motion_min_inlier_fraction);
    v("blur_guard_frames", blur_guard_frames);
  }
};

enum class FrameFlag { kOk, kBlurred, kBlack, kFrozen };
constexpr std::array<EnumName<FrameFlag>, 4> kFrameFlagNames{{
    {FrameFlag::kOk, "ok"},
    {FrameFlag::kBlurred, "blurred"},
    {FrameFlag::kBlack, "black"},
    {FrameFlag::kFrozen, "frozen"},
}};
constexpr std::span<const EnumName<FrameFlag>> EnumNames(FrameFlag) { return kFrameFlagNames; }

// What the caller feeds for every left frame: small grey images of the left frame and its
// synchronised right frame (the caller downscales with PrepareAnalysisImage).
struct FrameObservation {
  int64_t left_frame = 0;
  double time_s = 0;
  cv::Mat left_small, right_small;  // CV_8UC1, width analysis_width_px
};

// Grey (from BGR, BGRA or grey CV_8U) image downscaled with area averaging to
// options.analysis_width_px, keeping the aspect ratio. InputError on empty or non-8-bit input.
cv::Mat PrepareAnalysisImage(const cv::Mat& bgr_or_gray, const SelectOptions& options);

// Variance of the Laplacian of a grey CV_8U image (the sharpness score).
double LaplacianVariance(const cv::Mat& gray, int laplacian_ksize);

// Fraction of an image rectangle of `size` covered by the same rectangle mapped through the
// 3x3 transform `a_to_b` (pixel coordinates of image a to those of image b); 0 when the mapped
// rectangle is not a convex quadrilateral in front of the camera.
double WarpedRectangleOverlap(const cv::Matx33d& a_to_b, cv::Size size);

struct Selection {
  int64_t left_frame = 0;
  double time_s = 0;
  double sharpness_left = 0, sharpness_right = 0;  // raw scores (variance of Laplacian)
  double relative_sharpness = 0;                   // min over both cameras of score / running level
  double overlap_prev = 1.0;  // overlap with the previously selected pair (1 for the first)
  // Tracking from the previous selection was lost before this one: overlap_prev is 0 (unknown).
  bool after_tracking_loss = false;
};

struct SelectStats {
  int64_t frames = 0, blurred = 0, black = 0, frozen = 0;
  int64_t jerky = 0;     // of the blurred frames, those flagged by the motion cue
  int64_t guarded = 0;   // good frames not selectable for a blurred neighbour (blur_guard_frames)
  int64_t selected = 0;  // selections returned so far
  int64_t tracking_losses = 0;  // times the overlap with the last selection became unknown
  // Runs of consecutive flagged frames (same flag), for reports.
  struct Stretch {
    int64_t first_frame, last_frame;
    FrameFlag flag;
  };
  std::vector<Stretch> stretches;
  nlohmann::json ToJson() const;
};

class PairSelector {
 public:
  // InputError if options fail Check().
  explicit PairSelector(const SelectOptions& options);

  // Feed frames in order (strictly increasing left_frame; InputError otherwise, or when the
  // images are empty, not CV_8UC1 or of a size different from the first frame's). Returns the
  // selections decided by this frame (usually none; never one older than max_window_frames - 1
  // frames before the current frame, so a caller buffering max_window_frames frames always
  // still has the selected frame's full-resolution images).
  std::vector<Selection> Push(const FrameObservation& observation);
  // End of stream: decides the open window.
  std::vector<Selection> Finish();

  const SelectStats& stats() const { return stats_; }
  // Flag of the frame last pushed.
  FrameFlag last_flag() const { return last_flag_; }
  // Overlap of the frame last pushed with the last selected pair's left image, before any
  // selection this frame decided; negative when unknown (no selection yet, or tracking lost).
  double last_overlap() const { return last_overlap_; }

 private:
  // A pushed frame kept for re-seeding the tracker when a past frame of the window is selected.
  struct Buffered {
    int64_t left_frame = 0;
    double time_s = 0;
    cv::Mat left_small;
    bool trackable = false;  // neither black nor frozen
    Selection candidate;     // scores of the frame, valid when good
    bool good = false;
    int64_t window = -1;  // id of the candidate window the frame was judged in; -1: none
    double overlap = -1;  // its overlap with the last selection then
  };
  enum class State { kSelectNextGood, kTracking };

  FrameFlag Classify(const FrameObservation& observation, Selection* scores);
  void UpdateLevel(double* level, double sharpness, double dt_s, bool blurred) const;
  void UpdateStretches(int64_t left_frame, FrameFlag flag);
  // Feeds a trackable frame to the motion cue; true when its motion is a jerk.
  bool UpdateMotion(const FrameObservation& observation);
  // A frame was flagged blurred: buffered frames within blur_guard_frames before it are no
  // longer good, and the window's candidate is picked again without them.
  void GuardBefore(int64_t left_frame);
  // Seeds corners on `image` (the new reference) and resets the tracked point sets.
  bool SeedTracker(const cv::Mat& image);
  // Tracks the point sets from the last tracked image into `image`; false when lost.
  bool TrackInto(const cv::Mat& image);
  // Overlap of the reference with the last tracked image; negative when lost.
  double EstimateOverlap();
  // Makes buffer_[index] the reference and tracks it through the later buffered frames, judging
  // those from judge_from_frame on as live frames; returns the index where tracking was lost
  // (index itself when it cannot be seeded), else the size.
  size_t ReseedFromBuffered(size_t index, int64_t judge_from_frame);
  Selection Select(const Selection& candidate, double overlap, bool after_loss);
  std::vector<Selection> CloseWindow();
  // Tracks from the selected buffered frame on (a tracking loss when it has too few corners);
  // judge_after_guard for a pending selection, whose frames after its guard came while it waited.
  void TrackFrom(int64_t left_frame, bool judge_after_guard);
  // Makes candidate the next good frame to select once its guard has passed.
  void SetPending(const Selection& candidate, double overlap, bool after_loss);
  // Selects the pending next good frame and seeds the tracker on it.
  std::vector<Selection> SelectPending();

  SelectOptions options_;
  SelectStats stats_;
  FrameFlag last_flag_ = FrameFlag::kOk;
  double last_overlap_ = -1;

  bool have_previous_ = false;
  int64_t previous_frame_ = 0;
  double previous_time_s_ = 0;
  cv::Size image_size_;
  cv::Mat previous_left_, previous_right_;
  bool level_initialised_ = false;
  double level_left_ = 0, level_right_ = 0;
  double level_time_s_ = 0;  // time of the last running-level update

  State state_ = State::kSelectNextGood;
  bool next_after_loss_ = false;  // the next kSelectNextGood selection follows a tracking loss
  // kSelectNextGood: the good frame to select once blur_guard_frames frames have passed.
  bool have_pending_ = false;
  Selection pending_;
  double pending_overlap_ = -1;
  bool pending_after_loss_ = false;
  bool tracker_active_ = false;  // a reference is being tracked (none yet, or lost)
  // Tracker: corners on the reference image and where they are in the last tracked image.
  cv::Mat tracked_image_;
  std::vector<cv::Mat> tracked_pyramid_;  // of tracked_image_, reused by the next frame
  std::vector<cv::Point2f> reference_points_, current_points_;

  bool window_open_ = false;
  int window_frames_ = 0;
  bool have_candidate_ = false;
  Selection best_candidate_;
  double best_candidate_overlap_ = 0;

  int64_t window_id_ = 0;  // incremented when a window opens

  // Motion cue: the last trackable left image and the recent frame-to-frame motions.
  bool have_motion_image_ = false;
  cv::Mat motion_image_;
  int64_t motion_frame_ = 0;
  // First trackable frame: the mean frame interval since it converts the threshold to pixels.
  bool have_motion_start_ = false;
  int64_t motion_start_frame_ = 0;
  double motion_start_time_s_ = 0;
  std::deque<cv::Point2d> recent_motion_;  // the reference
  // The reference has settled (agreeing motions, or motion_settle_max_frames passed).
  bool motion_settled_ = false;
  int64_t motion_frames_ = 0;              // trackable frames fed to the cue
  std::deque<int64_t> settle_frames_;      // while settling: the frame each recent motion starts at
  bool settle_disagreed_ = false;          // some window of settle motions disagreed
  int64_t settled_from_frame_ = 0;         // the first pair's earliest frame
  std::deque<cv::Point2d> jerk_motion_;    // the current run of jerky motions
  std::deque<cv::Point2d> latest_motion_;  // the last motion_change_frames motions, any verdict
  bool have_blurred_ = false;
  int64_t last_blurred_frame_ = 0;

  std::deque<Buffered> buffer_;
};

}  // namespace reefmesh
