#pragma once
// H.264 MP4 encoding with the FFmpeg libraries (libx264, yuv420p), with an optional AAC audio
// track (mono, float samples in [-1, 1]).
//
// The file is written under a temporary name beside the target (same extension) and renamed
// into place by Close(), so an interrupted run never leaves a partial video under the final
// name. Output is byte-for-byte reproducible for the same frames, samples and options across
// processes (no creation time is stored, x264 is deterministic for a fixed thread count). Within
// one process, the first file written with audio can differ from later ones (measured with
// FFmpeg 5.1; the decoded frames differ by a few levels): compare runs of separate processes.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <span>
#include <string>

#include "util/status.h"

namespace reefmesh {

struct VideoWriterOptions {
  // Frame size in pixels; both must be even (yuv420p).
  int width = 1280;
  int height = 720;
  // Constant frame rate, frames per second.
  int fps = 30;
  // x264 constant rate factor, 0 (lossless) to 51 (worst); ~18 is visually lossless.
  int crf = 20;
  // x264 speed preset (ultrafast ... veryslow).
  std::string x264_preset = "medium";
  // Encoder threads; fixed so the output does not depend on the machine.
  int encoder_threads = 1;
  // Keyframe interval in frames.
  int gop_frames = 60;
  // Whether the file carries an AAC audio track.
  bool audio = true;
  // Audio sample rate, Hz.
  int audio_sample_rate_hz = 48000;
  // AAC bit rate, bits per second.
  int audio_bitrate_bps = 64000;

  Status Check() const;
};

class VideoWriter {
 public:
  // Opens the encoder(s) and a temporary output file beside `path`. Throws InputError for
  // options that fail Check(), ProcessingError when FFmpeg cannot open the codecs or the file.
  VideoWriter(const std::string& path, const VideoWriterOptions& options);
  // Removes the temporary file if Close() was not called.
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // Appends one CV_8UC3 BGR frame of the configured size (InputError otherwise).
  void WriteFrame(const cv::Mat& bgr);
  // Appends mono audio samples (any count per call); values are clamped to [-1, 1]. InputError
  // when the writer has no audio track.
  void WriteAudio(std::span<const float> samples);
  // Flushes the encoders, writes the trailer and renames the file into place. Pads audio with
  // silence to the video's duration. Throws ProcessingError on failure.
  void Close();

  int64_t frames_written() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace reefmesh
