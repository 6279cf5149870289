#pragma once
// Tiny test videos written with the FFmpeg libraries: MPEG-4 part 2 video (with B-frames, so
// decode order differs from presentation order), explicit PTS (variable frame rates), optional
// mono AAC audio, optional "faststart" (index at the front, so a truncated file stays readable).

#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/channel_layout.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

namespace reefmesh::testing {

struct TestVideoSpec {
  int fps = 30;                 // nominal rate (CFR time base 1/fps)
  std::vector<int64_t> pts_ms;  // non-empty: explicit PTS in milliseconds (time base 1/1000)
  int gop_frames = 12;
  int max_b_frames = 2;
  int quality = 2;  // mpeg4 qscale, 1 best
  bool faststart = false;
  std::vector<float> audio;  // mono samples; empty for no audio track
  int audio_rate = 16000;
  // Motion JPEG in full-range YUV (yuvj420p, as many cameras record) instead of MPEG-4 in
  // video-range yuv420p; use a container that holds it (.mkv, .avi).
  bool full_range_mjpeg = false;
};

inline void Check(int rc, const char* what) {
  if (rc < 0)
    throw std::runtime_error(std::string("test video: ") + what + " failed: " + std::to_string(rc));
}

inline void WriteTestVideo(const std::string& path, const std::vector<cv::Mat>& frames,
                           const TestVideoSpec& spec) {
  AVFormatContext* out = nullptr;
  Check(avformat_alloc_output_context2(&out, nullptr, nullptr, path.c_str()), "alloc output");
  const bool vfr = !spec.pts_ms.empty();
  const AVRational video_tb = vfr ? AVRational{1, 1000} : AVRational{1, spec.fps};

  const AVPixelFormat pix_fmt = spec.full_range_mjpeg ? AV_PIX_FMT_YUVJ420P : AV_PIX_FMT_YUV420P;
  const AVCodec* vcodec =
      avcodec_find_encoder(spec.full_range_mjpeg ? AV_CODEC_ID_MJPEG : AV_CODEC_ID_MPEG4);
  AVStream* vs = avformat_new_stream(out, nullptr);
  AVCodecContext* venc = avcodec_alloc_context3(vcodec);
  venc->width = frames[0].cols;
  venc->height = frames[0].rows;
  venc->pix_fmt = pix_fmt;
  venc->time_base = video_tb;
  venc->framerate = AVRational{spec.fps, 1};
  venc->gop_size = spec.gop_frames;
  venc->max_b_frames = spec.full_range_mjpeg ? 0 : spec.max_b_frames;
  venc->flags |= AV_CODEC_FLAG_QSCALE;
  venc->global_quality = FF_QP2LAMBDA * spec.quality;
  venc->thread_count = 1;
  if (out->oformat->flags & AVFMT_GLOBALHEADER) venc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  Check(avcodec_open2(venc, vcodec, nullptr), "open video encoder");
  avcodec_parameters_from_context(vs->codecpar, venc);
  vs->time_base = video_tb;
  vs->avg_frame_rate = AVRational{spec.fps, 1};

  AVStream* as = nullptr;
  AVCodecContext* aenc = nullptr;
  if (!spec.audio.empty()) {
    const AVCodec* acodec = avcodec_find_encoder(AV_CODEC_ID_AAC);
    as = avformat_new_stream(out, nullptr);
    aenc = avcodec_alloc_context3(acodec);
    aenc->sample_fmt = AV_SAMPLE_FMT_FLTP;
    aenc->sample_rate = spec.audio_rate;
    AVChannelLayout mono = AV_CHANNEL_LAYOUT_MONO;
    av_channel_layout_copy(&aenc->ch_layout, &mono);
    aenc->bit_rate = 96000;
    aenc->time_base = AVRational{1, spec.audio_rate};
    if (out->oformat->flags & AVFMT_GLOBALHEADER) aenc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    Check(avcodec_open2(aenc, acodec, nullptr), "open audio encoder");
    avcodec_parameters_from_context(as->codecpar, aenc);
    as->time_base = aenc->time_base;
  }
  Check(avio_open(&out->pb, path.c_str(), AVIO_FLAG_WRITE), "open file");
  AVDictionary* options = nullptr;
  if (spec.faststart) av_dict_set(&options, "movflags", "faststart", 0);
  Check(avformat_write_header(out, &options), "write header");
  av_dict_free(&options);

  AVPacket* packet = av_packet_alloc();
  auto drain = [&](AVCodecContext* enc, AVStream* stream) {
    while (avcodec_receive_packet(enc, packet) == 0) {
      av_packet_rescale_ts(packet, enc->time_base, stream->time_base);
      packet->stream_index = stream->index;
      Check(av_interleaved_write_frame(out, packet), "write packet");
    }
  };
  AVFrame* frame = av_frame_alloc();
  frame->format = pix_fmt;
  frame->width = venc->width;
  frame->height = venc->height;
  Check(av_frame_get_buffer(frame, 0), "frame buffer");
  SwsContext* sws = sws_getContext(venc->width, venc->height, AV_PIX_FMT_BGR24, venc->width,
                                   venc->height, pix_fmt, SWS_BILINEAR, nullptr, nullptr, nullptr);
  for (size_t i = 0; i < frames.size(); ++i) {
    Check(av_frame_make_writable(frame), "writable");
    const uint8_t* src[1] = {frames[i].data};
    const int src_stride[1] = {static_cast<int>(frames[i].step[0])};
    sws_scale(sws, src, src_stride, 0, venc->height, frame->data, frame->linesize);
    frame->pts = vfr ? spec.pts_ms[i] : static_cast<int64_t>(i);
    Check(avcodec_send_frame(venc, frame), "send video frame");
    drain(venc, vs);
  }
  avcodec_send_frame(venc, nullptr);
  drain(venc, vs);
  if (aenc) {
    AVFrame* af = av_frame_alloc();
    af->format = AV_SAMPLE_FMT_FLTP;
    af->sample_rate = spec.audio_rate;
    av_channel_layout_copy(&af->ch_layout, &aenc->ch_layout);
    af->nb_samples = aenc->frame_size;
    Check(av_frame_get_buffer(af, 0), "audio buffer");
    for (size_t start = 0; start < spec.audio.size(); start += aenc->frame_size) {
      Check(av_frame_make_writable(af), "writable");
      float* dst = reinterpret_cast<float*>(af->data[0]);
      for (int k = 0; k < aenc->frame_size; ++k) {
        dst[k] = start + k < spec.audio.size() ? spec.audio[start + k] : 0.0f;
      }
      af->pts = static_cast<int64_t>(start);
      Check(avcodec_send_frame(aenc, af), "send audio frame");
      drain(aenc, as);
    }
    avcodec_send_frame(aenc, nullptr);
    drain(aenc, as);
    av_frame_free(&af);
    avcodec_free_context(&aenc);
  }
  Check(av_write_trailer(out), "trailer");
  sws_freeContext(sws);
  av_frame_free(&frame);
  av_packet_free(&packet);
  avcodec_free_context(&venc);
  avio_closep(&out->pb);
  avformat_free_context(out);
}

// Smooth random texture (8-bit BGR), the stand-in for a seafloor.
inline cv::Mat RandomTexture(int width, int height, uint32_t seed, double blur_px = 1.5) {
  cv::Mat noise(height, width, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), blur_px);
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  cv::Mat bgr;
  cv::cvtColor(noise, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

// Frame i of a test clip: a texture panning diagonally plus a frame-number bar code, so that
// every frame differs from its neighbours.
inline cv::Mat PanningFrame(const cv::Mat& texture, int width, int height, int i, int dx = 0) {
  const int x = 4 + 2 * i + dx, y = 4 + (i % 17);
  cv::Mat frame = texture(cv::Rect(x, y, width, height)).clone();
  for (int bit = 0; bit < 8; ++bit) {
    cv::rectangle(frame, cv::Rect(bit * 8, 0, 8, 8),
                  (i >> bit) & 1 ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0), cv::FILLED);
  }
  return frame;
}

// PSNR of two images, dB (infinite when equal).
inline double Psnr(const cv::Mat& a, const cv::Mat& b) { return cv::PSNR(a, b); }

}  // namespace reefmesh::testing
