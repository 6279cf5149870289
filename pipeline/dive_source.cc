#include "dive_source.h"

#include <algorithm>
#include <cmath>

namespace reefmesh {
namespace {

// Extra right frames decoded before a segment's first pair, so that a sync offset that drifts
// by a frame or two within the segment still finds its partner frames.
constexpr int kRightSeekMarginFrames = 3;

}  // namespace

DiveSource::DiveSource(const std::vector<std::string>& left_chapters,
                       const std::vector<std::string>& right_chapters,
                       const StereoCalibration& calibration,
                       const VideoReaderOptions& video_options, const SyncOptions& sync_options,
                       const SelectOptions& select_options, const TimeSpan& span)
    : span_(span), select_options_(select_options), selector_(select_options) {
  left_ = std::make_unique<VideoReader>(left_chapters, video_options);
  right_ = std::make_unique<VideoReader>(right_chapters, video_options);
  const VideoInfo& l = left_->info();
  const VideoInfo& r = right_->info();
  const auto size_text = [](int w, int h) { return std::to_string(w) + "x" + std::to_string(h); };
  for (const auto& [info, name] :
       {std::pair{&l, left_chapters.front()}, {&r, right_chapters.front()}}) {
    if (info->width != calibration.image_width || info->height != calibration.image_height) {
      throw InputError(name + ": video is " + size_text(info->width, info->height) +
                       " but the calibration is for " +
                       size_text(calibration.image_width, calibration.image_height));
    }
  }
  // The two cameras must run at the same rate for frame offsets to mean anything.
  if (std::abs(l.fps - r.fps) > 0.01 * l.fps) {
    throw InputError("videos have different frame rates: " + left_chapters.front() + " " +
                     std::to_string(l.fps) + " fps, " + right_chapters.front() + " " +
                     std::to_string(r.fps) + " fps");
  }
  sync_ = SynchroniseDive(left_chapters, right_chapters, calibration, sync_options, span_);
  if (span_.start_s > 0) {
    left_seek_ = left_->Seek(span_.start_s);
    // Right frame j shows left frame j + offset: the right stream starts offset frames earlier
    // (kRightSeekMarginFrames more, for drift within the span; DecodeOne skips the extra frames).
    const double frame_s = 1.0 / l.fps;
    const int offset = OffsetAt(sync_, span_.start_s);
    right_seek_ =
        right_->Seek(std::max(0.0, span_.start_s - (offset + kRightSeekMarginFrames) * frame_s));
  }
}

double DiveSource::span_duration_s() const {
  const double end_s =
      left_->info().duration_s > 0 ? std::min(span_.end_s, left_->info().duration_s) : span_.end_s;
  return std::isfinite(end_s) ? std::max(0.0, end_s - std::max(0.0, span_.start_s)) : 0.0;
}

bool DiveSource::DecodeOne() {
  DecodedFrame left;
  if (!left_->ReadDecoded(&left, &left_bgr_)) return false;
  if (left.time_s >= span_.end_s - kSeekTimeTolerance_s) return false;  // the segment's end
  ++frames_decoded_;
  decoded_time_s_ = left.time_s;
  // Right frame j shows the instant of left frame j + offset, so left frame i pairs with
  // right frame i - offset.
  const int64_t want_right = left.index - OffsetAt(sync_, left.time_s);
  // Advance the right stream to the frame that shows this instant (frames before it are skipped;
  // a right stream that starts later leaves early left frames without a partner).
  while (!right_valid_ || right_frame_.index < want_right) {
    if (!right_->ReadDecoded(&right_frame_, &right_bgr_)) break;
    right_valid_ = true;
  }
  if (!right_valid_ || right_frame_.index < want_right) return false;  // right stream ended
  if (right_frame_.index != want_right) return true;  // no partner yet (negative time): skip

  BufferedFrame f{left.index, right_frame_.index, left.time_s, std::move(left.picture),
                  right_frame_.picture};
  FrameObservation obs;
  obs.left_frame = f.left_frame;
  obs.time_s = f.time_s;
  obs.left_small = PrepareAnalysisImage(left_bgr_, select_options_);
  obs.right_small = PrepareAnalysisImage(right_bgr_, select_options_);
  buffer_.push_back(std::move(f));
  // The selector never decides on a frame older than max_window_frames: keep one more.
  while (static_cast<int>(buffer_.size()) > select_options_.max_window_frames + 1)
    buffer_.pop_front();
  Emit(selector_.Push(obs));
  return true;
}

void DiveSource::Emit(const std::vector<Selection>& selections) {
  for (const Selection& s : selections) {
    const auto it = std::find_if(buffer_.begin(), buffer_.end(), [&](const BufferedFrame& f) {
      return f.left_frame == s.left_frame;
    });
    if (it == buffer_.end()) {
      throw ProcessingError("pair selector chose left frame " + std::to_string(s.left_frame) +
                            " outside its window of " +
                            std::to_string(select_options_.max_window_frames) + " frames");
    }
    StereoPairItem item;
    item.pair_index = next_pair_index_++;
    item.left_frame = it->left_frame;
    item.right_frame = it->right_frame;
    item.left_time_s = it->time_s;
    item.selection = s;
    item.left = it->left.ToBgr();
    item.right = it->right.ToBgr();
    ready_.push_back(std::move(item));
  }
}

std::optional<StereoPairItem> DiveSource::Next() {
  while (ready_.empty() && !finished_) {
    if (!DecodeOne()) {
      finished_ = true;
      Emit(selector_.Finish());
    }
  }
  if (ready_.empty()) return std::nullopt;
  StereoPairItem item = std::move(ready_.front());
  ready_.pop_front();
  return item;
}

}  // namespace reefmesh
