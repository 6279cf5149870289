#include "io/video_writer.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/channel_layout.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include "util/check.h"

namespace reefmesh {
namespace {

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof(buf));
  return buf;
}

// Temporary name beside the target that keeps the extension, so the muxer is picked the same.
std::string TempPathFor(const std::string& path) {
  const std::filesystem::path p(path);
  std::filesystem::path tmp = p;
  tmp.replace_filename("." + p.stem().string() + ".partial" + p.extension().string());
  return tmp.string();
}

}  // namespace

Status VideoWriterOptions::Check() const {
  const Status s =
      FirstError({CheckRange("width", width, 2, 16384), CheckRange("height", height, 2, 16384),
                  CheckRange("fps", fps, 1, 1000), CheckRange("crf", crf, 0, 51),
                  CheckRange("encoder_threads", encoder_threads, 1, 64),
                  CheckRange("gop_frames", gop_frames, 1, 10000),
                  CheckRange("audio_sample_rate_hz", audio_sample_rate_hz, 8000, 96000),
                  CheckRange("audio_bitrate_bps", audio_bitrate_bps, 8000, 512000)});
  if (!s.ok()) return s;
  if (width % 2 != 0 || height % 2 != 0) {
    return Status::Invalid("width x height = " + std::to_string(width) + "x" +
                           std::to_string(height) + ": must both be even (yuv420p)");
  }
  return Status::Ok();
}

struct VideoWriter::Impl {
  std::string path, tmp_path;
  VideoWriterOptions options;
  AVFormatContext* format = nullptr;
  AVCodecContext* video = nullptr;
  AVCodecContext* audio = nullptr;
  AVStream* video_stream = nullptr;
  AVStream* audio_stream = nullptr;
  SwsContext* sws = nullptr;
  AVFrame* yuv = nullptr;
  AVFrame* pcm = nullptr;
  AVPacket* packet = nullptr;
  int64_t frames = 0;
  int64_t audio_samples_sent = 0;
  std::vector<float> audio_pending;
  // Frames are copied into this zeroed, padded buffer first: swscale reads a little past the
  // end of the last row, which must not be uninitialised memory (the output would vary).
  cv::Mat padded;
  bool file_open = false;
  bool closed = false;

  ~Impl() {
    if (sws) sws_freeContext(sws);
    av_frame_free(&yuv);
    av_frame_free(&pcm);
    av_packet_free(&packet);
    avcodec_free_context(&video);
    avcodec_free_context(&audio);
    if (format) {
      if (file_open) avio_closep(&format->pb);
      avformat_free_context(format);
    }
    if (!closed && !tmp_path.empty()) std::remove(tmp_path.c_str());
  }

  [[noreturn]] void Fail(const std::string& what, int code) const {
    throw ProcessingError(path + ": " + what + ": " + AvError(code));
  }

  // Sends `frame` (nullptr flushes) and writes every packet the encoder returns.
  void Encode(AVCodecContext* ctx, AVStream* stream, AVFrame* frame) {
    int ret = avcodec_send_frame(ctx, frame);
    if (ret < 0) Fail("encoding failed", ret);
    while (true) {
      ret = avcodec_receive_packet(ctx, packet);
      if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) return;
      if (ret < 0) Fail("encoding failed", ret);
      av_packet_rescale_ts(packet, ctx->time_base, stream->time_base);
      packet->stream_index = stream->index;
      ret = av_interleaved_write_frame(format, packet);
      if (ret < 0) Fail("writing a packet failed", ret);
    }
  }

  // Encodes whole AAC frames from audio_pending; with `final`, pads the last one with silence.
  void DrainAudio(bool final) {
    const int n = audio->frame_size;
    size_t used = 0;
    while (audio_pending.size() - used >= static_cast<size_t>(n) ||
           (final && used < audio_pending.size())) {
      const int ret = av_frame_make_writable(pcm);
      if (ret < 0) Fail("audio frame allocation failed", ret);
      float* dst = reinterpret_cast<float*>(pcm->data[0]);
      const size_t take = std::min<size_t>(n, audio_pending.size() - used);
      std::copy_n(audio_pending.begin() + used, take, dst);
      std::fill(dst + take, dst + n, 0.0f);
      pcm->nb_samples = n;
      pcm->pts = audio_samples_sent;
      audio_samples_sent += n;
      used += take;
      Encode(audio, audio_stream, pcm);
    }
    audio_pending.erase(audio_pending.begin(), audio_pending.begin() + used);
  }
};

VideoWriter::VideoWriter(const std::string& path, const VideoWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check().ThrowIfInvalid();
  av_log_set_level(AV_LOG_ERROR);  // x264 and AAC statistics would flood the log
  Impl& m = *impl_;
  m.path = path;
  m.options = options;
  m.tmp_path = TempPathFor(path);

  int ret = avformat_alloc_output_context2(&m.format, nullptr, nullptr, m.tmp_path.c_str());
  if (ret < 0 || !m.format)
    throw InputError(path + ": no muxer for this file name: " + AvError(ret));
  // No creation time or library version strings: identical input gives identical bytes.
  m.format->flags |= AVFMT_FLAG_BITEXACT;

  const AVCodec* h264 = avcodec_find_encoder_by_name("libx264");
  if (!h264) throw ProcessingError(path + ": FFmpeg has no libx264 encoder");
  m.video_stream = avformat_new_stream(m.format, nullptr);
  m.video = avcodec_alloc_context3(h264);
  if (!m.video_stream || !m.video) throw ProcessingError(path + ": out of memory");
  m.video->width = options.width;
  m.video->height = options.height;
  m.video->pix_fmt = AV_PIX_FMT_YUV420P;
  m.video->time_base = AVRational{1, options.fps};
  m.video->framerate = AVRational{options.fps, 1};
  m.video->gop_size = options.gop_frames;
  m.video->thread_count = options.encoder_threads;
  m.video->color_range = AVCOL_RANGE_MPEG;
  m.video->colorspace = AVCOL_SPC_SMPTE170M;  // swscale's default BGR->YUV matrix is BT.601
  m.video->color_primaries = AVCOL_PRI_SMPTE170M;
  m.video->color_trc = AVCOL_TRC_SMPTE170M;
  if (m.format->oformat->flags & AVFMT_GLOBALHEADER) m.video->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  av_opt_set(m.video->priv_data, "preset", options.x264_preset.c_str(), 0);
  av_opt_set_int(m.video->priv_data, "crf", options.crf, 0);
  ret = avcodec_open2(m.video, h264, nullptr);
  if (ret < 0) m.Fail("cannot open libx264 (x264_preset = " + options.x264_preset + "?)", ret);
  ret = avcodec_parameters_from_context(m.video_stream->codecpar, m.video);
  if (ret < 0) m.Fail("cannot set video parameters", ret);
  m.video_stream->time_base = m.video->time_base;
  m.video_stream->avg_frame_rate = m.video->framerate;

  if (options.audio) {
    const AVCodec* aac = avcodec_find_encoder(AV_CODEC_ID_AAC);
    if (!aac) throw ProcessingError(path + ": FFmpeg has no AAC encoder");
    m.audio_stream = avformat_new_stream(m.format, nullptr);
    m.audio = avcodec_alloc_context3(aac);
    if (!m.audio_stream || !m.audio) throw ProcessingError(path + ": out of memory");
    m.audio->sample_fmt = AV_SAMPLE_FMT_FLTP;
    m.audio->sample_rate = options.audio_sample_rate_hz;
    av_channel_layout_default(&m.audio->ch_layout, 1);
    m.audio->bit_rate = options.audio_bitrate_bps;
    m.audio->time_base = AVRational{1, options.audio_sample_rate_hz};
    m.audio->flags |= AV_CODEC_FLAG_BITEXACT;
    if (m.format->oformat->flags & AVFMT_GLOBALHEADER)
      m.audio->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    ret = avcodec_open2(m.audio, aac, nullptr);
    if (ret < 0) m.Fail("cannot open the AAC encoder", ret);
    ret = avcodec_parameters_from_context(m.audio_stream->codecpar, m.audio);
    if (ret < 0) m.Fail("cannot set audio parameters", ret);
    m.audio_stream->time_base = m.audio->time_base;
    m.pcm = av_frame_alloc();
    m.pcm->format = m.audio->sample_fmt;
    m.pcm->nb_samples = m.audio->frame_size;
    m.pcm->sample_rate = m.audio->sample_rate;
    av_channel_layout_copy(&m.pcm->ch_layout, &m.audio->ch_layout);
    ret = av_frame_get_buffer(m.pcm, 0);
    if (ret < 0) m.Fail("audio frame allocation failed", ret);
  }

  m.yuv = av_frame_alloc();
  m.yuv->format = AV_PIX_FMT_YUV420P;
  m.yuv->width = options.width;
  m.yuv->height = options.height;
  ret = av_frame_get_buffer(m.yuv, 0);
  if (ret < 0) m.Fail("video frame allocation failed", ret);
  // The line padding is never written by swscale but is read by the encoder: zero it, or the
  // output depends on what the allocator left there.
  for (AVBufferRef* buf : m.yuv->buf) {
    if (buf) std::memset(buf->data, 0, buf->size);
  }
  m.sws = sws_getContext(options.width, options.height, AV_PIX_FMT_BGR24, options.width,
                         options.height, AV_PIX_FMT_YUV420P,
                         SWS_BICUBIC | SWS_ACCURATE_RND | SWS_BITEXACT, nullptr, nullptr, nullptr);
  m.packet = av_packet_alloc();
  if (!m.sws || !m.packet) throw ProcessingError(path + ": cannot set up colour conversion");

  ret = avio_open(&m.format->pb, m.tmp_path.c_str(), AVIO_FLAG_WRITE);
  if (ret < 0) m.Fail("cannot open " + m.tmp_path + " for writing", ret);
  m.file_open = true;
  ret = avformat_write_header(m.format, nullptr);
  if (ret < 0) m.Fail("cannot write the header", ret);
}

VideoWriter::~VideoWriter() = default;

void VideoWriter::WriteFrame(const cv::Mat& bgr) {
  Impl& m = *impl_;
  if (m.closed) throw ProcessingError(m.path + ": WriteFrame after Close");
  if (bgr.type() != CV_8UC3 || bgr.cols != m.options.width || bgr.rows != m.options.height) {
    throw InputError(m.path + ": frame must be CV_8UC3 " + std::to_string(m.options.width) + "x" +
                     std::to_string(m.options.height) + ", got type " + std::to_string(bgr.type()) +
                     " " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows));
  }
  const int ret = av_frame_make_writable(m.yuv);
  if (ret < 0) m.Fail("video frame allocation failed", ret);
  if (m.padded.empty()) m.padded = cv::Mat::zeros(bgr.rows + 4, bgr.cols + 32, CV_8UC3);
  bgr.copyTo(m.padded(cv::Rect(0, 0, bgr.cols, bgr.rows)));
  const uint8_t* src[1] = {m.padded.data};
  const int src_stride[1] = {static_cast<int>(m.padded.step[0])};
  sws_scale(m.sws, src, src_stride, 0, bgr.rows, m.yuv->data, m.yuv->linesize);
  m.yuv->pts = m.frames++;
  m.Encode(m.video, m.video_stream, m.yuv);
}

void VideoWriter::WriteAudio(std::span<const float> samples) {
  Impl& m = *impl_;
  if (!m.audio) throw InputError(m.path + ": WriteAudio on a writer without audio");
  if (m.closed) throw ProcessingError(m.path + ": WriteAudio after Close");
  for (float s : samples) m.audio_pending.push_back(std::clamp(s, -1.0f, 1.0f));
  m.DrainAudio(false);
}

void VideoWriter::Close() {
  Impl& m = *impl_;
  if (m.closed) return;
  m.Encode(m.video, m.video_stream, nullptr);
  if (m.audio) {
    const int64_t video_samples = m.frames * m.options.audio_sample_rate_hz / m.options.fps;
    const int64_t have = m.audio_samples_sent + static_cast<int64_t>(m.audio_pending.size());
    if (have < video_samples)
      m.audio_pending.resize(m.audio_pending.size() + (video_samples - have), 0.0f);
    m.DrainAudio(true);
    m.Encode(m.audio, m.audio_stream, nullptr);
  }
  int ret = av_write_trailer(m.format);
  if (ret < 0) m.Fail("cannot write the trailer", ret);
  ret = avio_closep(&m.format->pb);
  m.file_open = false;
  if (ret < 0) m.Fail("closing the file failed", ret);
  std::error_code ec;
  std::filesystem::rename(m.tmp_path, m.path, ec);
  if (ec) throw ProcessingError(m.path + ": cannot rename " + m.tmp_path + ": " + ec.message());
  m.closed = true;
}

int64_t VideoWriter::frames_written() const { return impl_->frames; }

}  // namespace reefmesh
