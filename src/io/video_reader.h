#pragma once
// Video and audio decoding with the FFmpeg libraries, for GoPro-style dives: one logical stream
// over chapter files (GH010123.MP4, GH020123.MP4, ...) joined in order.
//
// Frames come out in presentation order with their PTS-true time (variable frame rate files keep
// their real timestamps). A truncated file (recording cut by a flat battery) ends cleanly after
// the last complete frame; corrupt packets are skipped and counted, never fatal.

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "util/check.h"
#include "util/status.h"

struct AVFrame;  // FFmpeg's, kept out of this header

namespace reefmesh {

// Upper bound of decode_threads: the machines this runs on have few cores.
inline constexpr int kMaxDecodeThreads = 16;

struct VideoReaderOptions {
  // FFmpeg decoder threads per stream (1 to 16; bounded because the machines have 2 cores).
  int decode_threads = 1;

  Status Check() const {
    return CheckRange("decode_threads", decode_threads, 1, kMaxDecodeThreads);
  }
  template <typename V>
  void Visit(V& v) {
    v("decode_threads", decode_threads);
  }
};

struct VideoInfo {
  int width = 0, height = 0;
  double fps = 0;          // average frame rate of the first chapter
  double duration_s = 0;   // sum of the chapters' video stream durations (from the headers)
  bool has_audio = false;  // every chapter has an audio stream
  int audio_sample_rate = 0;
  int64_t corrupt_packets = 0;  // updated as reading proceeds (see VideoReader::info())
  int64_t frames_decoded = 0;   // so far, including the frames a Seek decoded and dropped
  int chapters = 0;
  // Every chapter's sample index lists all its frames one duration apart (MP4/MOV at a constant
  // frame rate): VideoReader::Seek can jump to a keyframe and still number frames exactly.
  bool constant_rate_index = false;
};

// A stretch of a video's time line, seconds on the left video's clock; end_s may be infinite.
struct TimeSpan {
  double start_s = 0;
  double end_s = std::numeric_limits<double>::infinity();

  bool whole() const { return start_s <= 0 && !std::isfinite(end_s); }
};

// Frames whose time is within this of a requested start count as at or after it (PTS times are
// ticks times a rounded time base, so an exact frame time may come out a hair early).
inline constexpr double kSeekTimeTolerance_s = 1e-6;

// How VideoReader::Seek reached its position.
enum class SeekMethod {
  kNone,      // no seek was needed (the start is at or before the first frame)
  kKeyframe,  // av_seek_frame to the keyframe before the start, decoded forward from there
  kDecode,    // decoded from the start of the first chapter: the index does not prove a constant
              // frame rate (variable frame rate, or a container without a full sample index)
};

// One decoded frame: BGR8, `time_s` from the PTS (from the start of the first chapter).
struct VideoFrame {
  int64_t index = 0;
  double time_s = 0;
  cv::Mat image;
};

// A decoded picture kept in the decoder's own pixel format (shared, immutable): a whole-dive run
// buffers the last frames for the pair selector, and YUV 4:2:0 frames take half the memory of
// BGR ones.
class DecodedPicture {
 public:
  DecodedPicture() = default;
  explicit DecodedPicture(std::shared_ptr<const AVFrame> frame) : frame_(std::move(frame)) {}
  bool empty() const { return frame_ == nullptr; }
  int width() const;
  int height() const;
  // BGR8: the same pixels VideoReader::Read gives. Empty for an empty picture.
  cv::Mat ToBgr() const;
  const AVFrame* av_frame() const { return frame_.get(); }

 private:
  std::shared_ptr<const AVFrame> frame_;
};

// One decoded frame as it came out of the decoder (see DecodedPicture).
struct DecodedFrame {
  int64_t index = 0;
  double time_s = 0;
  DecodedPicture picture;
};

class VideoReader {  // one logical stream over GoPro-style chapter files joined in order
 public:
  // Opens every chapter once to check it. Throws InputError naming the file: missing, zero-byte,
  // not a video, no video stream, chapters of different size or frame rate; also for an empty
  // list or options that fail Check().
  explicit VideoReader(const std::vector<std::string>& chapter_paths,
                       const VideoReaderOptions& options = {});
  ~VideoReader();
  VideoReader(const VideoReader&) = delete;
  VideoReader& operator=(const VideoReader&) = delete;

  const VideoInfo& info() const;
  // Next frame in presentation order; false at the end (a truncated file ends cleanly; corrupt
  // packets are skipped and counted). Indices run on across chapters; time_s is the PTS from the
  // start of the first chapter (chapter k's PTS offset by the durations of chapters < k, a
  // chapter's duration being its last frame's PTS plus that frame's duration).
  bool Read(VideoFrame* frame);
  // The same frame as Read(), kept as decoded (DecodedPicture::ToBgr converts it later); with
  // `bgr`, also its BGR pixels, as Read() gives them.
  bool ReadDecoded(DecodedFrame* frame, cv::Mat* bgr = nullptr);

  // Positions the stream so that the next Read() returns the first frame whose time_s is at
  // least start_s - kSeekTimeTolerance_s, with the index and time_s that sequential decoding from
  // the first chapter's start gives it (frames before start_s are decoded, not converted, and
  // dropped). With info().constant_rate_index the reader jumps (av_seek_frame) to the keyframe
  // before start_s in the chapter that holds it, so the cost is that of the frames from that
  // keyframe on; a frame's index is then its chapter's first index plus its PTS over the frame
  // duration (exact for a constant frame rate). Otherwise (variable frame rate: index / fps is
  // not the index) it decodes from the start, exact but paying for every earlier frame. May be
  // called at any time; a start past the end leaves nothing to read.
  SeekMethod Seek(double start_s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Chapter list from "a.MP4,b.MP4" or from a text file listing one path per line ('#' comments,
// blank lines ignored; relative paths are relative to the list file's folder). A spec naming an
// existing file that does not end in a video extension is read as a list. InputError for an
// empty list.
std::vector<std::string> ParseChapterList(const std::string& spec);

// The whole audio track, mixed to mono, resampled to sample_rate (swresample); empty when the
// files have no audio (a chapter without audio makes the whole track empty: it could not be
// placed in time). Chapters joined. InputError for missing/unreadable files or sample_rate <= 0.
std::vector<float> ReadAudioMono(const std::vector<std::string>& chapter_paths, int sample_rate);

// The audio of `span` only: sample n is the instant span.start_s + n / sample_rate, chapter k's
// audio starting where the audio streams of chapters < k end (their header durations). Each
// chapter that holds part of the span is entered by av_seek_frame, so the cost is that of the
// span. Instants without audio (before a stream's first sample) are zeros; the result ends at
// span.end_s or at the end of the audio. Empty when the files have no audio, as ReadAudioMono.
std::vector<float> ReadAudioMonoSpan(const std::vector<std::string>& chapter_paths, int sample_rate,
                                     const TimeSpan& span);

}  // namespace reefmesh
