#include "sync/sync.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "geometry/stereo_rig.h"
#include "io/video_reader.h"
#include "util/check.h"

namespace reefmesh {
namespace {

// Added to |cross-spectrum| before the PHAT division, relative to its largest bin, so that
// empty bins (silence, zero padding) do not divide by zero.
constexpr double kPhatRelativeEpsilon = 1e-9;

double Clamp01(double x) { return std::clamp(x, 0.0, 1.0); }

struct Peak {
  double lag_samples = 0;  // sub-sample position of the main peak
  double confidence = 0;
};

// GCC-PHAT of two equally long segments at lags [-max_lag, max_lag], in order (a 1 x (2 max_lag
// + 1) row). Lag D means right(n) = left(n + D).
cv::Mat GccPhat(std::span<const float> left, std::span<const float> right, int max_lag) {
  const int n = static_cast<int>(std::min(left.size(), right.size()));
  const int size = cv::getOptimalDFTSize(n + max_lag + 1);
  auto prepare = [&](std::span<const float> x) {
    cv::Mat row = cv::Mat::zeros(1, size, CV_32F);
    double mean = 0;
    for (int i = 0; i < n; ++i) mean += x[i];
    mean /= std::max(n, 1);
    for (int i = 0; i < n; ++i) row.at<float>(0, i) = static_cast<float>(x[i] - mean);
    cv::Mat spectrum;
    cv::dft(row, spectrum, cv::DFT_COMPLEX_OUTPUT);
    return spectrum;
  };
  const cv::Mat l = prepare(left), r = prepare(right);
  cv::Mat cross;
  cv::mulSpectrums(l, r, cross, 0, /*conjB=*/true);
  std::vector<cv::Mat> parts;
  cv::split(cross, parts);
  cv::Mat magnitude;
  cv::magnitude(parts[0], parts[1], magnitude);
  double max_magnitude = 0;
  cv::minMaxLoc(magnitude, nullptr, &max_magnitude);
  magnitude += kPhatRelativeEpsilon * max_magnitude + std::numeric_limits<float>::min();
  cv::divide(parts[0], magnitude, parts[0]);
  cv::divide(parts[1], magnitude, parts[1]);
  cv::merge(parts, cross);
  cv::Mat correlation;
  cv::idft(cross, correlation, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
  cv::Mat lags(1, 2 * max_lag + 1, CV_32F);
  for (int lag = -max_lag; lag <= max_lag; ++lag) {
    lags.at<float>(0, lag + max_lag) = correlation.at<float>(0, (lag % size + size) % size);
  }
  return lags;
}

// The main peak of a GCC-PHAT lag row, smoothed first so that a smeared peak counts as a whole.
Peak PickPeak(cv::Mat lags, int exclusion_samples, double smoothing_samples) {
  const int max_lag = (lags.cols - 1) / 2;
  if (smoothing_samples > 0) {
    cv::GaussianBlur(lags, lags, cv::Size(0, 0), smoothing_samples, 0, cv::BORDER_REFLECT);
  }
  auto at = [&](int lag) {
    return lags.at<float>(0, std::clamp(lag, -max_lag, max_lag) + max_lag);
  };
  int best = 0;
  for (int lag = -max_lag; lag <= max_lag; ++lag) {
    if (at(lag) > at(best)) best = lag;
  }
  double second = 0;
  for (int lag = -max_lag; lag <= max_lag; ++lag) {
    if (std::abs(lag - best) > exclusion_samples) second = std::max(second, double(at(lag)));
  }
  Peak peak;
  const double c0 = at(best), cm = at(best - 1), cp = at(best + 1);
  const double denominator = cm - 2 * c0 + cp;
  const double delta = denominator < 0 ? 0.5 * (cm - cp) / denominator : 0;
  peak.lag_samples = best + std::clamp(delta, -0.5, 0.5);
  peak.confidence = c0 > 0 ? Clamp01(1.0 - second / c0) : 0;
  return peak;
}

// Drops windows below the confidence floor (keeping the best one) and fills the summary fields.
void Summarise(std::vector<SyncWindow> windows, double min_confidence, SyncResult* result) {
  if (windows.empty()) return;
  const auto best = std::max_element(
      windows.begin(), windows.end(),
      [](const SyncWindow& a, const SyncWindow& b) { return a.confidence < b.confidence; });
  const SyncWindow best_window = *best;
  const size_t before = windows.size();
  std::erase_if(windows, [&](const SyncWindow& w) { return w.confidence < min_confidence; });
  if (windows.empty()) windows.push_back(best_window);
  if (windows.size() < before) {
    result->note += (result->note.empty() ? "" : "; ") + std::to_string(before - windows.size()) +
                    " of " + std::to_string(before) + " windows dropped for low confidence";
  }
  result->windows = std::move(windows);
  result->offset_frames = result->windows.front().offset_frames;
  double sum = 0;
  for (const SyncWindow& w : result->windows) sum += w.confidence;
  result->confidence = sum / result->windows.size();
}

Status CheckSmoothing(const std::vector<double>& sigmas_s) {
  if (sigmas_s.empty()) return Status::Invalid("audio_peak_smoothing_s = []: needs at least one");
  for (double s : sigmas_s) {
    if (!(s >= 0) || !std::isfinite(s)) {
      return Status::Invalid("audio_peak_smoothing_s = " + FormatValue(s) + ": must be >= 0");
    }
  }
  return Status::Ok();
}

// Window starts (in units of the caller) along a span of `total`, `length` long, `step` apart;
// one window over everything when the span is shorter than a window.
std::vector<double> WindowStarts(double total, double length, double step) {
  std::vector<double> starts;
  for (double s = 0; s + length <= total; s += step) starts.push_back(s);
  if (starts.empty()) starts.push_back(0);
  return starts;
}

std::string FileName(const std::vector<std::string>& chapters) {
  return chapters.empty() ? "<none>" : chapters.front();
}

}  // namespace

Status VisualSyncOptions::Check() const {
  return FirstError({CheckAtLeast("frames_per_window", frames_per_window, 1),
                     CheckAtLeast("sample_spacing_frames", sample_spacing_frames, 1),
                     CheckAtLeast("max_windows", max_windows, 1),
                     CheckPositive("max_row_error_px", max_row_error_px),
                     features.Check().WithPrefix("features."), match.Check().WithPrefix("match.")});
}

Status SyncOptions::Check() const {
  return FirstError({CheckAtLeast("max_offset_frames", max_offset_frames, 0),
                     CheckRange("audio_sample_rate", audio_sample_rate, 1000, 192000),
                     CheckPositive("window_s", window_s),
                     CheckPositive("window_step_s", window_step_s),
                     CheckSmoothing(audio_peak_smoothing_s),
                     CheckRange("min_window_confidence", min_window_confidence, 0.0, 1.0),
                     CheckRange("min_audio_confidence", min_audio_confidence, 0.0, 1.0),
                     visual.Check().WithPrefix("visual.")});
}

nlohmann::json SyncResult::ToJson() const {
  nlohmann::json j;
  j["method"] = EnumToString(method);
  j["offset_frames"] = offset_frames;
  j["confidence"] = confidence;
  j["note"] = note;
  j["windows"] = nlohmann::json::array();
  for (const SyncWindow& w : windows) {
    j["windows"].push_back({{"left_time_s", w.left_time_s},
                            {"offset_frames", w.offset_frames},
                            {"confidence", w.confidence}});
  }
  return j;
}

int OffsetAt(const SyncResult& sync, double left_time_s) {
  const auto& w = sync.windows;
  if (w.empty()) return sync.offset_frames;
  if (left_time_s <= w.front().left_time_s) return w.front().offset_frames;
  if (left_time_s >= w.back().left_time_s) return w.back().offset_frames;
  for (size_t k = 1; k < w.size(); ++k) {
    if (left_time_s <= w[k].left_time_s) {
      const double span = w[k].left_time_s - w[k - 1].left_time_s;
      const double t = span > 0 ? (left_time_s - w[k - 1].left_time_s) / span : 1.0;
      return static_cast<int>(
          std::lround(w[k - 1].offset_frames + t * (w[k].offset_frames - w[k - 1].offset_frames)));
    }
  }
  return w.back().offset_frames;
}

SyncResult EstimateAudioSync(const std::vector<float>& left, const std::vector<float>& right,
                             int sample_rate, double fps, const SyncOptions& options) {
  options.Check().WithPrefix("sync.").ThrowIfInvalid();
  if (sample_rate <= 0)
    throw InputError("audio sync: sample_rate = " + std::to_string(sample_rate) + ": must be > 0");
  CheckPositive("fps", fps).WithPrefix("audio sync: ").ThrowIfInvalid();
  SyncResult result;
  result.method = SyncMethod::kAudio;
  const double frame_samples = sample_rate / fps;
  const int max_lag = static_cast<int>(std::ceil(options.max_offset_frames * frame_samples)) + 1;
  const int64_t total = static_cast<int64_t>(std::min(left.size(), right.size()));
  if (total < 2 * max_lag + 1) {
    result.note = "audio too short for sync (" + std::to_string(total) + " samples)";
    return result;
  }
  const int64_t length = std::min<int64_t>(total, std::llround(options.window_s * sample_rate));
  const int64_t step = std::max<int64_t>(1, std::llround(options.window_step_s * sample_rate));
  std::vector<SyncWindow> windows;
  for (int64_t start = 0; start == 0 || start + length <= total; start += step) {
    const cv::Mat lags = GccPhat(std::span(left).subspan(start, length),
                                 std::span(right).subspan(start, length), max_lag);
    std::optional<Peak> peak;
    for (double sigma_s : options.audio_peak_smoothing_s) {
      const Peak p =
          PickPeak(lags.clone(), static_cast<int>(std::ceil(frame_samples)), sigma_s * sample_rate);
      if (!peak || p.confidence > peak->confidence) peak = p;
    }
    SyncWindow w;
    w.left_time_s = (start + 0.5 * length) / sample_rate;
    w.offset_frames = static_cast<int>(std::lround(peak->lag_samples / frame_samples));
    w.confidence = peak->confidence;
    windows.push_back(w);
  }
  Summarise(std::move(windows), options.min_window_confidence, &result);
  return result;
}

namespace {

// Advances `reader` to frame `index` and returns its grey image (empty at the end of the video).
cv::Mat GreyFrameAt(VideoReader& reader, VideoFrame& current, bool& valid, int64_t index) {
  while (!valid || current.index < index) {
    if (!reader.Read(&current)) return {};
    valid = true;
  }
  if (current.index != index) return {};
  cv::Mat grey;
  cv::cvtColor(current.image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

// Matches whose rectified rows agree within the tolerance.
int EpipolarAgreeing(const Features& left, const Features& right, const StereoRig& rig,
                     const VisualSyncOptions& options) {
  const MatchResult matches = MatchFeatures(left, right, options.match);
  if (matches.matches.empty()) return 0;
  std::vector<cv::Point2d> lp, rp;
  for (const cv::DMatch& m : matches.matches) {
    lp.emplace_back(left.keypoints[m.queryIdx].pt);
    rp.emplace_back(right.keypoints[m.trainIdx].pt);
  }
  const auto lr = rig.LeftToRectified(lp);
  const auto rr = rig.RightToRectified(rp);
  int agreeing = 0;
  for (size_t k = 0; k < lr.size(); ++k) {
    if (std::abs(lr[k].y - rr[k].y) < options.max_row_error_px) ++agreeing;
  }
  return agreeing;
}

}  // namespace

SyncResult EstimateVisualSync(const std::vector<std::string>& left_chapters,
                              const std::vector<std::string>& right_chapters,
                              const StereoCalibration& calibration, const SyncOptions& options,
                              const TimeSpan& span) {
  options.Check().WithPrefix("sync.").ThrowIfInvalid();
  const VisualSyncOptions& vo = options.visual;
  const StereoRig rig(calibration);
  VideoReader left(left_chapters), right(right_chapters);
  for (const auto* reader : {&left, &right}) {
    const VideoInfo& info = reader->info();
    if (info.width != calibration.image_width || info.height != calibration.image_height) {
      throw InputError(FileName(reader == &left ? left_chapters : right_chapters) +
                       ": frame size " + std::to_string(info.width) + "x" +
                       std::to_string(info.height) + " differs from the calibration's " +
                       std::to_string(calibration.image_width) + "x" +
                       std::to_string(calibration.image_height));
    }
  }
  const double fps = left.info().fps;
  CheckPositive("fps", fps).WithPrefix(FileName(left_chapters) + ": ").ThrowIfInvalid();
  const int max_offset = options.max_offset_frames;
  const int64_t span_frames = int64_t(vo.frames_per_window - 1) * vo.sample_spacing_frames;
  // The stretch analysed: the whole dive, or the span (a segment) within it.
  const double span_start_s = std::max(0.0, span.start_s);
  const double end_s =
      left.info().duration_s > 0 ? std::min(left.info().duration_s, span.end_s) : span.end_s;
  const double duration_s = std::isfinite(end_s) ? end_s - span_start_s : 0.0;
  const int64_t span_first = std::llround(span_start_s * fps);

  SyncResult result;
  result.method = SyncMethod::kVisual;
  VideoFrame left_frame, right_frame;
  bool left_valid = false, right_valid = false;
  std::vector<SyncWindow> windows;
  for (double window_start_s : WindowStarts(duration_s, options.window_s, options.window_step_s)) {
    if (static_cast<int>(windows.size()) >= vo.max_windows) break;
    const double start_s = span_start_s + window_start_s;
    // Sampled left frames around the window centre; the first far enough in that every
    // candidate right frame i - offset exists. In a span the samples stay inside it (the right
    // frames may reach max_offset frames beyond: the search range around the span).
    const int64_t centre = std::llround((start_s + 0.5 * options.window_s) * fps);
    int64_t first = std::max<int64_t>(max_offset, centre - span_frames / 2);
    if (duration_s > 0) {
      const int64_t last_frame = std::llround(end_s * fps) - 1;
      first = std::min(first, std::max<int64_t>(max_offset, last_frame - max_offset - span_frames));
    }
    first = std::max(first, span_first);
    if (span_start_s > 0 && windows.empty()) {
      // A segment: start decoding near its first window instead of at the dive's start.
      left.Seek(first / fps);
      right.Seek(std::max<int64_t>(0, first - 2 * max_offset) / fps);
    }
    std::vector<Features> left_features;
    std::vector<int64_t> left_indices;
    for (int k = 0; k < vo.frames_per_window; ++k) {
      const int64_t i = first + int64_t(k) * vo.sample_spacing_frames;
      const cv::Mat grey = GreyFrameAt(left, left_frame, left_valid, i);
      if (grey.empty()) break;
      left_features.push_back(DetectFeatures(grey, vo.features));
      left_indices.push_back(i);
    }
    if (left_indices.empty()) break;
    // Right features of every frame a candidate offset needs, detected once each.
    std::map<int64_t, Features> right_features;
    for (int64_t j = std::max<int64_t>(0, left_indices.front() - max_offset);
         j <= left_indices.back() + max_offset; ++j) {
      const cv::Mat grey = GreyFrameAt(right, right_frame, right_valid, j);
      if (grey.empty()) break;
      right_features.emplace(j, DetectFeatures(grey, vo.features));
    }
    std::vector<int> scores(2 * max_offset + 1, 0);
    for (int offset = -max_offset; offset <= max_offset; ++offset) {
      for (size_t k = 0; k < left_indices.size(); ++k) {
        const auto it = right_features.find(left_indices[k] - offset);
        if (it == right_features.end()) continue;
        scores[offset + max_offset] += EpipolarAgreeing(left_features[k], it->second, rig, vo);
      }
    }
    int best = 0;  // index into scores; ties go to the smaller |offset|
    for (int k = 0; k < static_cast<int>(scores.size()); ++k) {
      const bool better =
          scores[k] > scores[best] ||
          (scores[k] == scores[best] && std::abs(k - max_offset) < std::abs(best - max_offset));
      if (better) best = k;
    }
    int second = 0;
    for (int k = 0; k < static_cast<int>(scores.size()); ++k) {
      if (std::abs(k - best) > 1) second = std::max(second, scores[k]);
    }
    SyncWindow w;
    w.left_time_s = left_indices[left_indices.size() / 2] / fps;
    w.offset_frames = best - max_offset;
    w.confidence = scores[best] > 0 ? Clamp01(1.0 - double(second) / scores[best]) : 0;
    windows.push_back(w);
  }
  if (windows.empty()) {
    result.note = "video too short for visual sync";
    return result;
  }
  Summarise(std::move(windows), options.min_window_confidence, &result);
  return result;
}

SyncResult EstimateVisualSync(const std::string& left_video, const std::string& right_video,
                              const StereoCalibration& calibration, const SyncOptions& options) {
  return EstimateVisualSync(std::vector<std::string>{left_video},
                            std::vector<std::string>{right_video}, calibration, options);
}

SyncResult SynchroniseDive(const std::vector<std::string>& left_chapters,
                           const std::vector<std::string>& right_chapters,
                           const StereoCalibration& calibration, const SyncOptions& options,
                           const TimeSpan& span) {
  options.Check().WithPrefix("sync.").ThrowIfInvalid();
  if (options.method == SyncMethod::kFixed) {
    SyncResult result;
    result.method = SyncMethod::kFixed;
    result.offset_frames = options.fixed_offset_frames;
    result.confidence = 1.0;
    result.note = "fixed offset from the options";
    return result;
  }
  if (options.method == SyncMethod::kVisual) {
    return EstimateVisualSync(left_chapters, right_chapters, calibration, options, span);
  }
  const VideoReader left(left_chapters), right(right_chapters);
  std::string missing;
  if (!left.info().has_audio)
    missing = FileName(left_chapters);
  else if (!right.info().has_audio)
    missing = FileName(right_chapters);
  if (!missing.empty()) {
    if (options.method == SyncMethod::kAudio) {
      throw InputError(missing + ": no audio track (sync.method = audio)");
    }
    SyncResult result =
        EstimateVisualSync(left_chapters, right_chapters, calibration, options, span);
    result.note = "no audio in " + missing + ": visual sync" +
                  (result.note.empty() ? "" : "; " + result.note);
    return result;
  }
  const std::vector<float> left_audio =
      ReadAudioMonoSpan(left_chapters, options.audio_sample_rate, span);
  const std::vector<float> right_audio =
      ReadAudioMonoSpan(right_chapters, options.audio_sample_rate, span);
  SyncResult audio = EstimateAudioSync(left_audio, right_audio, options.audio_sample_rate,
                                       left.info().fps, options);
  // Window times of a span's audio count from the span's start.
  for (SyncWindow& w : audio.windows) w.left_time_s += std::max(0.0, span.start_s);
  if (options.method == SyncMethod::kAudio || audio.confidence >= options.min_audio_confidence) {
    return audio;
  }
  SyncResult visual = EstimateVisualSync(left_chapters, right_chapters, calibration, options, span);
  SyncResult& chosen = visual.confidence > audio.confidence ? visual : audio;
  chosen.note = "audio confidence " + FormatValue(audio.confidence) + " below " +
                FormatValue(options.min_audio_confidence) + ": tried visual (confidence " +
                FormatValue(visual.confidence) + "), kept " + EnumToString(chosen.method) +
                (chosen.note.empty() ? "" : "; " + chosen.note);
  return chosen;
}

}  // namespace reefmesh
