#pragma once
// Video and audio decoding with the FFmpeg libraries, for GoPro-style dives: one logical stream
// over chapter files (GH010123.MP4, GH020123.MP4, ...) joined in order.
//
// Frames come out in presentation order with their PTS-true time (variable frame rate files keep
// their real timestamps). A truncated file (recording cut by a flat battery) ends cleanly after
// the last complete frame; corrupt packets are skipped and counted, never fatal.

#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "util/check.h"
#include "util/status.h"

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
  int chapters = 0;
};

// One decoded frame: BGR8, `time_s` from the PTS (from the start of the first chapter).
struct VideoFrame {
  int64_t index = 0;
  double time_s = 0;
  cv::Mat image;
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

}  // namespace reefmesh
