#pragma once
// The serial front of a whole-dive run: decodes the left and right videos in step (right frame
// = left frame + sync offset), scores every frame for the pair selector and hands out the
// selected stereo pairs, numbered in order, with their full-resolution images. Used by `run` and
// `extract` as the source of their flow graphs.

#include <cstdint>
#include <deque>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "io/calibration.h"
#include "io/video_reader.h"
#include "select/pair_selector.h"
#include "sync/sync.h"

namespace reefmesh {

// One selected stereo pair travelling through the graph.
struct StereoPairItem {
  int64_t pair_index = 0;   // 0-based, in selection order
  int64_t left_frame = 0;   // left video frame index
  int64_t right_frame = 0;  // right video frame index showing the same instant
  double left_time_s = 0;   // PTS of the left frame
  Selection selection;      // sharpness and overlap figures
  cv::Mat left, right;      // BGR8, full resolution
};

class DiveSource {
 public:
  // Opens both videos (InputError for unreadable files, different frame rates, or a size
  // different from the calibration's), synchronises them (or uses sync.method fixed).
  // With a span (one segment of a dive), sync uses that span only, both readers seek to its
  // start (VideoReader::Seek) and decoding stops at its end; frame indices and times stay those
  // of the whole dive. The selector starts afresh at the span's first frame.
  DiveSource(const std::vector<std::string>& left_chapters,
             const std::vector<std::string>& right_chapters, const StereoCalibration& calibration,
             const VideoReaderOptions& video_options, const SyncOptions& sync_options,
             const SelectOptions& select_options, const TimeSpan& span = {});

  // The next selected pair, or nullopt at the end of the dive.
  std::optional<StereoPairItem> Next();

  const SyncResult& sync() const { return sync_; }
  const VideoInfo& left_info() const { return left_->info(); }
  const VideoInfo& right_info() const { return right_->info(); }
  const SelectStats& select_stats() const { return selector_.stats(); }
  double decoded_time_s() const { return decoded_time_s_; }  // left time decoded so far
  int64_t frames_decoded() const { return frames_decoded_; }
  const TimeSpan& span() const { return span_; }
  // How each reader reached the span's start (kNone for a whole dive).
  SeekMethod left_seek() const { return left_seek_; }
  SeekMethod right_seek() const { return right_seek_; }
  // Left video time this source covers: the span, clipped to the video's duration.
  double span_duration_s() const;

 private:
  struct BufferedFrame {
    int64_t left_frame = 0, right_frame = 0;
    double time_s = 0;
    DecodedPicture left, right;  // converted to BGR again when selected
  };
  bool DecodeOne();  // false at the end of either stream
  void Emit(const std::vector<Selection>& selections);

  std::unique_ptr<VideoReader> left_, right_;
  TimeSpan span_;
  SeekMethod left_seek_ = SeekMethod::kNone, right_seek_ = SeekMethod::kNone;
  SyncResult sync_;
  SelectOptions select_options_;
  PairSelector selector_;
  std::deque<BufferedFrame> buffer_;  // last frames, enough to serve any selection
  std::deque<StereoPairItem> ready_;  // selected, not yet handed out
  DecodedFrame right_frame_;          // last right frame read
  // BGR of the last left and right frames read, for the selector's analysis only (buffered
  // frames stay decoded; the analysis grey must come from BGR: the luma plane differs from it
  // by about a level, enough to move turbid dives' pairs, docs/run.md).
  cv::Mat left_bgr_, right_bgr_;
  bool right_valid_ = false, finished_ = false;
  int64_t next_pair_index_ = 0;
  int64_t frames_decoded_ = 0;
  double decoded_time_s_ = 0;
};

}  // namespace reefmesh
