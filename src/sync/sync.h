#pragma once
// Synchronisation of the two cameras of a dive: the frame offset between the left and right
// videos, measured in windows along the dive so that a slow clock drift is followed.
//
// Convention: right frame j shows the instant of left frame j + offset (offset may be negative).
// Audio: GCC-PHAT (cross-correlation with phase-transform weighting) of the two mono tracks.
// Visual: for each candidate offset, SIFT matches between left frame i and right frame i - offset
// scored by how well they obey the calibrated epipolar geometry (rectified rows agree).

#include <array>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "features/detect.h"
#include "features/match.h"
#include "io/calibration.h"
#include "io/video_reader.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class SyncMethod { kAuto, kAudio, kVisual, kFixed };
constexpr std::array<EnumName<SyncMethod>, 4> kSyncMethodNames{{
    {SyncMethod::kAuto, "auto"},
    {SyncMethod::kAudio, "audio"},
    {SyncMethod::kVisual, "visual"},
    {SyncMethod::kFixed, "fixed"},
}};
constexpr std::span<const EnumName<SyncMethod>> EnumNames(SyncMethod) { return kSyncMethodNames; }

struct VisualSyncOptions {
  // Left frames sampled per window, spread evenly over it (>= 1).
  int frames_per_window = 5;
  // Distance between consecutive sampled frames (>= 1); close samples share right frames, so
  // a window decodes features of frames_per_window * spacing + 2 * max_offset_frames frames.
  int sample_spacing_frames = 3;
  // At most this many windows are measured (>= 1): each needs many feature detections.
  int max_windows = 3;
  // A match agrees with the epipolar geometry when its rectified rows differ by less (pixels of
  // the full-resolution rectified images, > 0).
  double max_row_error_px = 1.0;
  // Keypoint detection: SIFT on half-size images with at most 1000 keypoints (sync needs no
  // full resolution; this bounds the cost).
  FeatureOptions features = [] {
    FeatureOptions f;
    f.sift.max_features = 1000;
    f.sift.downscale = 2.0;
    f.sift.min_keypoints_per_mpx = 0;  // a budget of 1000 would always look like haze
    return f;
  }();
  // Descriptor matching (ratio test only: sync scores many offsets and needs speed, not purity).
  MatchOptions match{.cross_check = false};

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("frames_per_window", frames_per_window);
    v("sample_spacing_frames", sample_spacing_frames);
    v("max_windows", max_windows);
    v("max_row_error_px", max_row_error_px);
    v("features", features);
    v("match", match);
  }
};

struct SyncOptions {
  // auto: audio when both videos have audio (visual when its confidence is too low), else visual.
  SyncMethod method = SyncMethod::kAuto;
  // Search range in frames, either way (>= 0).
  int max_offset_frames = 60;
  // Rate the audio is analysed at, Hz (1000 to 192000). Reef sound (snapping shrimp, clicks) is
  // broadband and mostly above 4 kHz, while the rumble below differs between housings: 24 kHz
  // keeps the band up to 12 kHz (docs/sync.md: 8 kHz lost the synthetic dives' clicks).
  int audio_sample_rate = 24000;
  // Length of each measurement window, seconds (> 0).
  double window_s = 20.0;
  // Distance between window starts, seconds (> 0); drift is followed from window to window.
  double window_step_s = 60.0;
  // Offset used by method fixed (CLI --offset N).
  int fixed_offset_frames = 0;
  // Gaussian sigmas (seconds, each >= 0, at least one) smoothing the GCC-PHAT correlation before
  // peak picking; each window keeps the most confident. Clock drift smears the peak within a
  // window (1 frame per 2 min over 20 s: 5.5 ms) and smoothing gathers it, but it flattens the
  // sharp peak of a steady clock below the noise: 0 (none) keeps that one.
  std::vector<double> audio_peak_smoothing_s = {0.0, 0.003};
  // Windows whose confidence is below this are dropped (the best one is always kept), in [0, 1].
  double min_window_confidence = 0.2;
  // auto falls back from audio to visual when the audio confidence is below this, in [0, 1].
  double min_audio_confidence = 0.3;
  // Visual method settings.
  VisualSyncOptions visual;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("method", method);
    v("max_offset_frames", max_offset_frames);
    v("audio_sample_rate", audio_sample_rate);
    v("window_s", window_s);
    v("window_step_s", window_step_s);
    v("fixed_offset_frames", fixed_offset_frames);
    v("audio_peak_smoothing_s", audio_peak_smoothing_s);
    v("min_window_confidence", min_window_confidence);
    v("min_audio_confidence", min_audio_confidence);
    v("visual", visual);
  }
};

struct SyncWindow {
  double left_time_s = 0;  // centre of the window on the left video's clock
  int offset_frames = 0;
  double confidence = 0;
};

struct SyncResult {
  SyncMethod method = SyncMethod::kFixed;  // the method actually used
  int offset_frames = 0;            // at the first window: right frame j = left frame j + offset
  std::vector<SyncWindow> windows;  // one per window along the dive, in time order
  double confidence = 0;            // in [0, 1]: mean of the windows' confidences
  std::string note;                 // e.g. "no audio in right.mp4: visual sync"
  nlohmann::json ToJson() const;    // method name, offset, windows, confidence, note
};

// Offset in frames at a left-video time: linear interpolation of the windows' offsets between
// window centres, then rounding to the nearest frame; constant before the first and after the
// last centre. No windows: sync.offset_frames.
int OffsetAt(const SyncResult& sync, double left_time_s);

// Audio: GCC-PHAT of the two mono tracks per window; the sub-sample peak converted to frames
// and rounded; confidence 1 - (second peak / main peak), the second peak taken more than one
// frame away from the main one. InputError for bad options, sample_rate or fps.
SyncResult EstimateAudioSync(const std::vector<float>& left, const std::vector<float>& right,
                             int sample_rate, double fps, const SyncOptions& options);

// Visual: for candidate offsets in [-max_offset_frames, max_offset_frames], match features between
// left frame i and right frame i - offset on frames_per_window sampled frames per window and count
// the matches whose rectified rows agree within max_row_error_px; the largest count wins.
// Confidence 1 - (best count of the offsets more than one frame away / best count).
// With a span (a segment of the dive), windows lie inside it only and the readers seek to it.
SyncResult EstimateVisualSync(const std::vector<std::string>& left_chapters,
                              const std::vector<std::string>& right_chapters,
                              const StereoCalibration& calibration, const SyncOptions& options,
                              const TimeSpan& span = {});
SyncResult EstimateVisualSync(const std::string& left_video, const std::string& right_video,
                              const StereoCalibration& calibration, const SyncOptions& options);

// Whole dive: dispatch by method (fixed / audio / visual / auto with fallback, said in note).
// With a span (one segment of a dive split across nodes), only the audio or video of that span
// is used (ReadAudioMonoSpan, seeking readers) and window times stay on the whole dive's clock.
SyncResult SynchroniseDive(const std::vector<std::string>& left_chapters,
                           const std::vector<std::string>& right_chapters,
                           const StereoCalibration& calibration, const SyncOptions& options,
                           const TimeSpan& span = {});

}  // namespace reefmesh
