#include "io/video_reader.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <new>
#include <optional>
#include <sstream>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/channel_layout.h>
#include <libavutil/imgutils.h>
#include <libswresample/swresample.h>
#include <libswscale/swscale.h>
}

namespace reefmesh {
namespace {

// Relative difference of the average frame rates above which two chapters are not one stream.
constexpr double kFrameRateTolerance = 1e-3;

// When the keyframe a seek lands on shows a later instant than the requested start (the
// demuxer's index may hold decode times, earlier than presentation times with B-frames), the
// seek is repeated this many frames earlier, then twice as many, and so on.
constexpr int64_t kSeekRetryFrames = 4;

std::string AvErrorText(int code) {
  char buffer[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buffer, sizeof(buffer));
  return buffer;
}

struct FormatDeleter {
  void operator()(AVFormatContext* f) const { avformat_close_input(&f); }
};
struct CodecDeleter {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct PacketDeleter {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct FrameDeleter {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct SwsDeleter {
  void operator()(SwsContext* s) const { sws_freeContext(s); }
};
struct SwrDeleter {
  void operator()(SwrContext* s) const { swr_free(&s); }
};
using FormatPtr = std::unique_ptr<AVFormatContext, FormatDeleter>;
using CodecPtr = std::unique_ptr<AVCodecContext, CodecDeleter>;
using PacketPtr = std::unique_ptr<AVPacket, PacketDeleter>;
using FramePtr = std::unique_ptr<AVFrame, FrameDeleter>;

// Decoded frames to BGR8, with the same flags everywhere so that VideoReader::Read and
// DecodedPicture::ToBgr give the same pixels.
void ConvertToBgr(const AVFrame* f, std::unique_ptr<SwsContext, SwsDeleter>* sws, cv::Mat* out) {
  sws->reset(sws_getCachedContext(sws->release(), f->width, f->height,
                                  static_cast<AVPixelFormat>(f->format), f->width, f->height,
                                  AV_PIX_FMT_BGR24, SWS_BILINEAR, nullptr, nullptr, nullptr));
  if (!*sws) throw ProcessingError("cannot convert decoded frames to BGR");
  out->create(f->height, f->width, CV_8UC3);
  uint8_t* dst[4] = {out->data, nullptr, nullptr, nullptr};
  int dst_stride[4] = {static_cast<int>(out->step[0]), 0, 0, 0};
  sws_scale(sws->get(), f->data, f->linesize, 0, f->height, dst, dst_stride);
}

// Buffers for the pictures a reader hands out, one pool for all of its chapters. A picture is
// not a reference into the decoder's own pool: that pool is freed only once every frame taken
// from it is released, and until then it keeps each returned buffer, so the frames a caller keeps
// across a chapter change (the source's selection window) would hold the old decoder's whole pool
// while the next chapter's decoder fills a new one (about 70 frames more at each change of a
// 1280x720 joined dive, docs/run.md session 25). Copying into buffers of one pool that outlives
// the chapters keeps the count of buffers flat for about 0.7 % of a run's CPU (decoding: 11 %);
// separately allocated copies fragment the heap instead (70 MB more peak RSS).
class PicturePool {
 public:
  PicturePool() = default;
  PicturePool(const PicturePool&) = delete;
  PicturePool& operator=(const PicturePool&) = delete;
  // Frees the pool once the last picture taken from it is released.
  ~PicturePool() { av_buffer_pool_uninit(&pool_); }

  // Copies the decoder's frame into a shared, immutable picture and releases the decoder's.
  DecodedPicture Take(AVFrame* decoded, const std::string& path) {
    const auto format = static_cast<AVPixelFormat>(decoded->format);
    if (pool_ == nullptr || format != format_ || decoded->width != width_ ||
        decoded->height != height_) {
      av_buffer_pool_uninit(&pool_);  // pictures of the old size keep theirs until released
      const int size = av_image_get_buffer_size(format, decoded->width, decoded->height, kAlign);
      if (size < 0) Fail(path, size);
      pool_ = av_buffer_pool_init(static_cast<size_t>(size), av_buffer_alloc);
      if (pool_ == nullptr) throw std::bad_alloc();
      format_ = format;
      width_ = decoded->width;
      height_ = decoded->height;
    }
    AVFrame* f = av_frame_alloc();
    if (f == nullptr) throw std::bad_alloc();
    std::shared_ptr<const AVFrame> picture(f, [](const AVFrame* p) {
      AVFrame* q = const_cast<AVFrame*>(p);
      av_frame_free(&q);
    });
    f->format = format;
    f->width = width_;
    f->height = height_;
    f->buf[0] = av_buffer_pool_get(pool_);
    if (f->buf[0] == nullptr) throw std::bad_alloc();
    int rc = av_image_fill_arrays(f->data, f->linesize, f->buf[0]->data, format, width_,
                                  height_, kAlign);
    if (rc >= 0) rc = av_frame_copy(f, decoded);
    if (rc >= 0) rc = av_frame_copy_props(f, decoded);
    av_frame_unref(decoded);
    if (rc < 0) Fail(path, rc);
    return DecodedPicture(std::move(picture));
  }

 private:
  static constexpr int kAlign = 32;  // row alignment of the copies (swscale's SIMD rows)
  [[noreturn]] static void Fail(const std::string& path, int rc) {
    if (rc == AVERROR(ENOMEM)) throw std::bad_alloc();
    throw ProcessingError(path + ": cannot copy a decoded frame (" + AvErrorText(rc) + ")");
  }
  AVBufferPool* pool_ = nullptr;
  AVPixelFormat format_ = AV_PIX_FMT_NONE;
  int width_ = 0, height_ = 0;
};

// Opens a media file and reads its stream headers; InputError naming the file otherwise.
FormatPtr OpenMedia(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path + ": no such file");
  if (std::filesystem::file_size(path, ec) == 0) throw InputError(path + ": empty file (0 bytes)");
  AVFormatContext* raw = nullptr;
  int rc = avformat_open_input(&raw, path.c_str(), nullptr, nullptr);
  if (rc < 0) throw InputError(path + ": not a readable video (" + AvErrorText(rc) + ")");
  FormatPtr format(raw);
  rc = avformat_find_stream_info(format.get(), nullptr);
  if (rc < 0) throw InputError(path + ": cannot read stream info (" + AvErrorText(rc) + ")");
  return format;
}

CodecPtr OpenDecoder(const std::string& path, const AVStream* stream, int threads) {
  const AVCodec* codec = avcodec_find_decoder(stream->codecpar->codec_id);
  if (!codec)
    throw InputError(path + ": no decoder for the codec of stream " +
                     std::to_string(stream->index));
  CodecPtr ctx(avcodec_alloc_context3(codec));
  if (!ctx) throw ProcessingError("out of memory allocating a decoder");
  avcodec_parameters_to_context(ctx.get(), stream->codecpar);
  ctx->thread_count = threads;
  ctx->pkt_timebase = stream->time_base;
  const int rc = avcodec_open2(ctx.get(), codec, nullptr);
  if (rc < 0) throw InputError(path + ": cannot open decoder (" + AvErrorText(rc) + ")");
  return ctx;
}

// Seconds of the video stream according to the headers (0 when unknown).
double HeaderDuration(const AVFormatContext* format, const AVStream* stream) {
  if (stream->duration != AV_NOPTS_VALUE && stream->duration > 0) {
    return stream->duration * av_q2d(stream->time_base);
  }
  if (format->duration != AV_NOPTS_VALUE && format->duration > 0) {
    return static_cast<double>(format->duration) / AV_TIME_BASE;
  }
  return 0;
}

bool IsVideoExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  for (const char* known : {".mp4", ".mov", ".m4v", ".mkv", ".avi", ".mts", ".ts", ".lrv"}) {
    if (ext == known) return true;
  }
  return false;
}

std::string Trim(const std::string& s) {
  const auto begin = s.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  const auto end = s.find_last_not_of(" \t\r\n");
  return s.substr(begin, end - begin + 1);
}

// What the demuxer's sample index of one chapter's video stream says about its frames.
struct ChapterIndex {
  int64_t frames = 0;       // frames in the index; 0 when it does not list every frame
  int64_t frame_ticks = 0;  // the one step between consecutive entries, 0 if the steps differ
  int64_t start_pts = AV_NOPTS_VALUE;
  double time_base_s = 0;
  double end_s = 0;  // chapter-relative end of the last frame, computed as Read computes it

  bool constant_rate() const { return frames > 0 && frame_ticks > 0; }
};

// MP4/MOV index every sample (in decode order, decode times): all steps equal means a constant
// frame rate, and then a frame's index is its PTS over the step. Other containers index only
// keyframes (or nothing): not proven.
ChapterIndex IndexOf(AVStream* stream) {
  ChapterIndex c;
  c.time_base_s = av_q2d(stream->time_base);
  c.start_pts = stream->start_time;
  const int entries = avformat_index_get_entries_count(stream);
  if (entries < 2 || stream->nb_frames != entries) return c;
  std::vector<int64_t> times;
  times.reserve(entries);
  for (int i = 0; i < entries; ++i) times.push_back(avformat_index_get_entry(stream, i)->timestamp);
  std::sort(times.begin(), times.end());
  const int64_t step = times[1] - times[0];
  if (step <= 0) return c;
  for (int i = 2; i < entries; ++i) {
    if (times[i] - times[i - 1] != step) return c;
  }
  c.frames = entries;
  c.frame_ticks = step;
  // Read: end = (last PTS - start PTS) * time base + the last frame's duration.
  c.end_s = static_cast<double>((entries - 1) * step) * c.time_base_s + step * c.time_base_s;
  return c;
}

using SwrPtr = std::unique_ptr<SwrContext, SwrDeleter>;

// A resampler from the decoder's audio to mono float at `sample_rate`.
SwrPtr MonoResampler(const std::string& path, const AVCodecContext& decoder, int sample_rate) {
  AVChannelLayout in_layout;
  if (decoder.ch_layout.order == AV_CHANNEL_ORDER_UNSPEC || decoder.ch_layout.nb_channels == 0) {
    av_channel_layout_default(&in_layout, std::max(1, decoder.ch_layout.nb_channels));
  } else {
    av_channel_layout_copy(&in_layout, &decoder.ch_layout);
  }
  AVChannelLayout mono = AV_CHANNEL_LAYOUT_MONO;
  SwrContext* raw_swr = nullptr;
  const int rc = swr_alloc_set_opts2(&raw_swr, &mono, AV_SAMPLE_FMT_FLT, sample_rate, &in_layout,
                                     decoder.sample_fmt, decoder.sample_rate, 0, nullptr);
  av_channel_layout_uninit(&in_layout);
  SwrPtr swr(raw_swr);
  if (rc < 0 || swr_init(swr.get()) < 0) {
    throw InputError(path + ": cannot resample its audio (" + AvErrorText(rc) + ")");
  }
  return swr;
}

// Resamples `in_count` input samples (nullptr, 0: flushes the delay) onto the end of `out`.
void AppendResampled(SwrContext* swr, const uint8_t** in, int in_count, std::vector<float>& out) {
  const int capacity = swr_get_out_samples(swr, in_count);
  if (capacity <= 0) return;
  const size_t old_size = out.size();
  out.resize(old_size + capacity);
  uint8_t* dst = reinterpret_cast<uint8_t*>(out.data() + old_size);
  const int got = swr_convert(swr, &dst, capacity, in, in_count);
  out.resize(old_size + std::max(got, 0));
}

}  // namespace

struct VideoReader::Impl {
  std::vector<std::string> paths;
  VideoReaderOptions options;
  VideoInfo info;
  double nominal_frame_s = 0;  // 1 / fps, for frames without a duration

  // The chapter being decoded.
  size_t next_chapter = 0;
  FormatPtr format;
  CodecPtr decoder;
  int stream_index = -1;
  double time_base_s = 0;
  int64_t start_pts = AV_NOPTS_VALUE;
  int64_t last_pts = AV_NOPTS_VALUE;
  double chapter_end_s = 0;  // chapter-relative end of the latest frame (PTS + duration)
  bool draining = false;
  double chapter_offset_s = 0;  // start of the current chapter on the first chapter's clock
  int64_t next_index = 0;
  PacketPtr packet{av_packet_alloc()};
  FramePtr frame{av_frame_alloc()};
  std::unique_ptr<SwsContext, SwsDeleter> sws;
  PicturePool pictures;  // buffers of the pictures ReadDecoded hands out, across chapters

  std::vector<ChapterIndex> chapter_index;  // per chapter, from the constructor
  // After a keyframe seek, indices come from the PTS (chapter_first_index + PTS / frame_ticks)
  // until the chapter ends.
  bool index_from_pts = false;
  int64_t chapter_first_index = 0;
  std::optional<DecodedFrame> pending;  // the frame a seek stopped at, returned by the next Read

  void OpenChapter(size_t k) {
    format = OpenMedia(paths[k]);
    stream_index = av_find_best_stream(format.get(), AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
    if (stream_index < 0) throw InputError(paths[k] + ": no video stream");
    const AVStream* stream = format->streams[stream_index];
    decoder = OpenDecoder(paths[k], stream, options.decode_threads);
    time_base_s = av_q2d(stream->time_base);
    start_pts = stream->start_time;
    last_pts = AV_NOPTS_VALUE;
    chapter_end_s = 0;
    draining = false;
    chapter_first_index = next_index;
    index_from_pts = false;
  }

  void CloseChapter() {
    chapter_offset_s += chapter_end_s;
    decoder.reset();
    format.reset();
    index_from_pts = false;
  }

  // Back to the state of a new reader.
  void Restart() {
    decoder.reset();
    format.reset();
    next_chapter = 0;
    chapter_offset_s = 0;
    next_index = 0;
    index_from_pts = false;
    pending.reset();
  }

  // Decodes the next frame into `frame` (the caller converts and unrefs it); false at the end.
  bool DecodeNext(int64_t* index, double* time_s) {
    while (true) {
      if (!decoder) {
        if (next_chapter >= paths.size()) return false;
        OpenChapter(next_chapter++);
      }
      int rc = avcodec_receive_frame(decoder.get(), frame.get());
      if (rc == 0) {
        ++info.frames_decoded;
        int64_t pts = frame->best_effort_timestamp;
        if (pts == AV_NOPTS_VALUE) pts = frame->pts;
        if (start_pts == AV_NOPTS_VALUE) start_pts = pts;
        double rel_s = pts == AV_NOPTS_VALUE ? chapter_end_s : (pts - start_pts) * time_base_s;
        const double duration_s =
            frame->pkt_duration > 0 ? frame->pkt_duration * time_base_s : nominal_frame_s;
        chapter_end_s = std::max(chapter_end_s, rel_s + duration_s);
        last_pts = pts;
        const int64_t ticks = chapter_index[next_chapter - 1].frame_ticks;
        if (index_from_pts && pts != AV_NOPTS_VALUE && ticks > 0) {
          *index = chapter_first_index +
                   std::llround(static_cast<double>(pts - start_pts) / static_cast<double>(ticks));
          next_index = *index + 1;
        } else {
          *index = next_index++;
        }
        *time_s = chapter_offset_s + rel_s;
        return true;
      }
      if (rc == AVERROR_EOF) {
        CloseChapter();
        continue;
      }
      if (rc != AVERROR(EAGAIN)) {
        ++info.corrupt_packets;  // a decode error: the decoder drops that frame
        if (draining) continue;
      }
      if (draining) {
        // Should not happen (a drained decoder reports EOF); end the chapter anyway.
        CloseChapter();
        continue;
      }
      rc = av_read_frame(format.get(), packet.get());
      if (rc < 0) {
        // End of file, or a read error of a truncated file: decode what was read.
        avcodec_send_packet(decoder.get(), nullptr);
        draining = true;
        continue;
      }
      SendPacket();
    }
  }

  // Sends the packet just read to the decoder if it is a sound packet of the video stream.
  void SendPacket() {
    if (packet->stream_index != stream_index) {
      av_packet_unref(packet.get());
      return;
    }
    if (packet->flags & AV_PKT_FLAG_CORRUPT) {  // e.g. cut short by truncation
      ++info.corrupt_packets;
      av_packet_unref(packet.get());
      return;
    }
    const int rc = avcodec_send_packet(decoder.get(), packet.get());
    av_packet_unref(packet.get());
    if (rc < 0 && rc != AVERROR(EAGAIN)) ++info.corrupt_packets;
  }

  bool Read(VideoFrame* out) {
    DecodedFrame decoded;
    if (!ReadDecoded(&decoded, &out->image)) return false;
    out->index = decoded.index;
    out->time_s = decoded.time_s;
    return true;
  }

  bool ReadDecoded(DecodedFrame* out, cv::Mat* bgr) {
    if (pending) {
      *out = std::move(*pending);
      pending.reset();
    } else {
      if (!DecodeNext(&out->index, &out->time_s)) return false;
      out->picture = pictures.Take(frame.get(), paths[next_chapter - 1]);
    }
    if (bgr != nullptr) ConvertToBgr(out->picture.av_frame(), &sws, bgr);
    return true;
  }

  // Positions chapter k's demuxer at the keyframe before chapter-relative time rel_s and feeds
  // that keyframe to the decoder. Returns false when decoding must start at the chapter's start
  // instead (a start before the first keyframe, or a failed seek; the chapter is then reopened).
  bool SeekInChapter(size_t k, double rel_s) {
    const ChapterIndex& c = chapter_index[k];
    const int64_t start = c.start_pts == AV_NOPTS_VALUE ? 0 : c.start_pts;
    int64_t back_ticks = 0;
    while (true) {
      const int64_t target =
          start + static_cast<int64_t>(std::floor(rel_s / c.time_base_s)) - back_ticks;
      if (target <= start ||
          av_seek_frame(format.get(), stream_index, target, AVSEEK_FLAG_BACKWARD) < 0) {
        return false;
      }
      avcodec_flush_buffers(decoder.get());
      draining = false;
      // The first video packet after the seek is the keyframe decoding restarts from.
      bool found = false;
      while (av_read_frame(format.get(), packet.get()) >= 0) {
        if (packet->stream_index == stream_index) {
          found = true;
          break;
        }
        av_packet_unref(packet.get());
      }
      if (!found) return false;
      const int64_t keyframe_pts = packet->pts != AV_NOPTS_VALUE ? packet->pts : packet->dts;
      if (keyframe_pts != AV_NOPTS_VALUE &&
          (keyframe_pts - start) * c.time_base_s > rel_s + kSeekTimeTolerance_s) {
        // It shows a later instant than the start: frames in between would be missing.
        av_packet_unref(packet.get());
        back_ticks = std::max(2 * back_ticks, kSeekRetryFrames * c.frame_ticks);
        continue;
      }
      SendPacket();
      return true;
    }
  }

  SeekMethod Seek(double start_s) {
    Restart();
    if (start_s <= kSeekTimeTolerance_s) return SeekMethod::kNone;
    // The chapter holding start_s, with its first index and start time, from the indices.
    size_t k = 0;
    int64_t first_index = 0;
    double offset_s = 0;
    bool proven = true;
    for (; k < paths.size(); ++k) {
      const ChapterIndex& c = chapter_index[k];
      if (!c.constant_rate()) {
        proven = false;
        break;
      }
      if (start_s < offset_s + c.end_s - kSeekTimeTolerance_s || k + 1 == paths.size()) break;
      offset_s += c.end_s;
      first_index += c.frames;
    }
    SeekMethod method = SeekMethod::kDecode;
    if (proven) {
      method = SeekMethod::kKeyframe;
      next_chapter = k;
      next_index = first_index;
      chapter_offset_s = offset_s;
      OpenChapter(next_chapter++);
      if (SeekInChapter(k, start_s - offset_s)) {
        index_from_pts = true;
      } else {
        decoder.reset();
        format.reset();
        next_chapter = k;
        OpenChapter(next_chapter++);
      }
    }
    // Decode forward, dropping the frames before the start (not converted: that is the cost).
    int64_t index = 0;
    double time_s = 0;
    while (DecodeNext(&index, &time_s)) {
      if (time_s >= start_s - kSeekTimeTolerance_s) {
        pending = DecodedFrame{index, time_s, pictures.Take(frame.get(), paths[next_chapter - 1])};
        break;
      }
      av_frame_unref(frame.get());
    }
    return method;
  }
};

VideoReader::VideoReader(const std::vector<std::string>& chapter_paths,
                         const VideoReaderOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check().WithPrefix("video.").ThrowIfInvalid();
  if (chapter_paths.empty()) throw InputError("video: empty chapter list");
  impl_->paths = chapter_paths;
  impl_->options = options;
  VideoInfo& info = impl_->info;
  info.chapters = static_cast<int>(chapter_paths.size());
  info.has_audio = true;
  for (size_t k = 0; k < chapter_paths.size(); ++k) {
    const std::string& path = chapter_paths[k];
    FormatPtr format = OpenMedia(path);
    const int vs = av_find_best_stream(format.get(), AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
    if (vs < 0) throw InputError(path + ": no video stream");
    AVStream* stream = format->streams[vs];
    impl_->chapter_index.push_back(IndexOf(stream));
    const int width = stream->codecpar->width, height = stream->codecpar->height;
    AVRational rate = stream->avg_frame_rate;
    if (rate.num <= 0 || rate.den <= 0) rate = stream->r_frame_rate;
    const double fps = rate.num > 0 && rate.den > 0 ? av_q2d(rate) : 0;
    if (width <= 0 || height <= 0) throw InputError(path + ": video stream without a frame size");
    if (k == 0) {
      info.width = width;
      info.height = height;
      info.fps = fps;
    } else {
      if (width != info.width || height != info.height) {
        throw InputError(path + ": frame size " + std::to_string(width) + "x" +
                         std::to_string(height) + " differs from the first chapter's " +
                         std::to_string(info.width) + "x" + std::to_string(info.height));
      }
      if (std::abs(fps - info.fps) > kFrameRateTolerance * std::max(fps, info.fps)) {
        throw InputError(path + ": frame rate " + FormatValue(fps) +
                         " differs from the first chapter's " + FormatValue(info.fps));
      }
    }
    info.duration_s += HeaderDuration(format.get(), stream);
    const int as = av_find_best_stream(format.get(), AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0);
    if (as < 0) {
      info.has_audio = false;
    } else if (k == 0) {
      info.audio_sample_rate = format->streams[as]->codecpar->sample_rate;
    }
  }
  if (!info.has_audio) info.audio_sample_rate = 0;
  info.constant_rate_index = std::all_of(impl_->chapter_index.begin(), impl_->chapter_index.end(),
                                         [](const ChapterIndex& c) { return c.constant_rate(); });
  impl_->nominal_frame_s = info.fps > 0 ? 1.0 / info.fps : 0;
}

VideoReader::~VideoReader() = default;

const VideoInfo& VideoReader::info() const { return impl_->info; }

bool VideoReader::Read(VideoFrame* frame) { return impl_->Read(frame); }

bool VideoReader::ReadDecoded(DecodedFrame* frame, cv::Mat* bgr) {
  return impl_->ReadDecoded(frame, bgr);
}

int DecodedPicture::width() const { return frame_ ? frame_->width : 0; }

int DecodedPicture::height() const { return frame_ ? frame_->height : 0; }

cv::Mat DecodedPicture::ToBgr() const {
  if (!frame_) return {};
  std::unique_ptr<SwsContext, SwsDeleter> sws;
  cv::Mat bgr;
  ConvertToBgr(frame_.get(), &sws, &bgr);
  return bgr;
}

SeekMethod VideoReader::Seek(double start_s) { return impl_->Seek(start_s); }

std::vector<std::string> ParseChapterList(const std::string& spec) {
  std::vector<std::string> paths;
  std::error_code ec;
  if (spec.find(',') == std::string::npos && !IsVideoExtension(spec) &&
      std::filesystem::is_regular_file(spec, ec)) {
    std::ifstream in(spec);
    if (!in) throw InputError(spec + ": cannot read chapter list");
    const std::filesystem::path folder = std::filesystem::path(spec).parent_path();
    std::string line;
    while (std::getline(in, line)) {
      const auto hash = line.find('#');
      if (hash != std::string::npos) line.resize(hash);
      line = Trim(line);
      if (line.empty()) continue;
      std::filesystem::path p(line);
      paths.push_back(p.is_absolute() || folder.empty() ? p.string() : (folder / p).string());
    }
    if (paths.empty()) throw InputError(spec + ": chapter list names no files");
    return paths;
  }
  std::stringstream in(spec);
  std::string item;
  while (std::getline(in, item, ',')) {
    item = Trim(item);
    if (!item.empty()) paths.push_back(item);
  }
  if (paths.empty()) throw InputError("chapter list '" + spec + "' names no files");
  return paths;
}

std::vector<float> ReadAudioMono(const std::vector<std::string>& chapter_paths, int sample_rate) {
  if (sample_rate <= 0) {
    throw InputError("audio sample_rate = " + std::to_string(sample_rate) + ": must be > 0");
  }
  // Check every chapter first: a chapter without audio empties the whole track.
  std::vector<FormatPtr> formats;
  for (const std::string& path : chapter_paths) {
    formats.push_back(OpenMedia(path));
    if (av_find_best_stream(formats.back().get(), AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0) < 0) {
      return {};
    }
  }
  std::vector<float> samples;
  PacketPtr packet(av_packet_alloc());
  FramePtr frame(av_frame_alloc());
  for (size_t k = 0; k < formats.size(); ++k) {
    AVFormatContext* format = formats[k].get();
    const std::string& path = chapter_paths[k];
    const int as = av_find_best_stream(format, AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0);
    CodecPtr decoder = OpenDecoder(path, format->streams[as], 1);
    const SwrPtr swr = MonoResampler(path, *decoder, sample_rate);
    int rc = 0;
    auto convert = [&](const uint8_t** in, int in_count) {
      AppendResampled(swr.get(), in, in_count, samples);
    };
    bool draining = false;
    while (true) {
      rc = avcodec_receive_frame(decoder.get(), frame.get());
      if (rc == 0) {
        convert(const_cast<const uint8_t**>(frame->extended_data), frame->nb_samples);
        av_frame_unref(frame.get());
        continue;
      }
      if (rc == AVERROR_EOF || draining) break;
      rc = av_read_frame(format, packet.get());
      if (rc < 0) {
        avcodec_send_packet(decoder.get(), nullptr);
        draining = true;
        continue;
      }
      if (packet->stream_index == as && !(packet->flags & AV_PKT_FLAG_CORRUPT)) {
        avcodec_send_packet(decoder.get(), packet.get());  // a bad packet is skipped
      }
      av_packet_unref(packet.get());
    }
    convert(nullptr, 0);  // flush the resampler's delay
  }
  return samples;
}

std::vector<float> ReadAudioMonoSpan(const std::vector<std::string>& chapter_paths, int sample_rate,
                                     const TimeSpan& span) {
  if (span.whole()) return ReadAudioMono(chapter_paths, sample_rate);
  if (sample_rate <= 0) {
    throw InputError("audio sample_rate = " + std::to_string(sample_rate) + ": must be > 0");
  }
  std::vector<FormatPtr> formats;
  for (const std::string& path : chapter_paths) {
    formats.push_back(OpenMedia(path));
    if (av_find_best_stream(formats.back().get(), AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0) < 0) {
      return {};
    }
  }
  // Output sample n of the whole track is the instant n / sample_rate; the span keeps [first, end).
  const int64_t first = std::llround(std::max(0.0, span.start_s) * sample_rate);
  const int64_t end = std::isfinite(span.end_s) ? std::llround(span.end_s * sample_rate)
                                                : std::numeric_limits<int64_t>::max();
  std::vector<float> samples;
  PacketPtr packet(av_packet_alloc());
  FramePtr frame(av_frame_alloc());
  double chapter_start_s = 0;
  for (size_t k = 0; k < formats.size(); ++k) {
    AVFormatContext* format = formats[k].get();
    const std::string& path = chapter_paths[k];
    const int as = av_find_best_stream(format, AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0);
    AVStream* stream = format->streams[as];
    const double chapter_end_s = chapter_start_s + HeaderDuration(format, stream);
    if (chapter_end_s <= span.start_s) {
      chapter_start_s = chapter_end_s;
      continue;
    }
    if (chapter_start_s >= span.end_s) break;
    const double time_base_s = av_q2d(stream->time_base);
    const int64_t start_pts = stream->start_time == AV_NOPTS_VALUE ? 0 : stream->start_time;
    CodecPtr decoder = OpenDecoder(path, stream, 1);
    const double rel_start_s = span.start_s - chapter_start_s;
    if (rel_start_s > 0) {
      const int64_t target =
          start_pts + static_cast<int64_t>(std::floor(rel_start_s / time_base_s));
      if (av_seek_frame(format, as, target, AVSEEK_FLAG_BACKWARD) >= 0) {
        avcodec_flush_buffers(decoder.get());
      }
    }
    const SwrPtr swr = MonoResampler(path, *decoder, sample_rate);
    int rc = 0;
    // This chapter's audio from its first decoded frame on, placed by that frame's PTS.
    std::vector<float> chapter;
    std::optional<int64_t> chapter_first;  // whole-track sample of chapter[0]
    auto convert = [&](const uint8_t** in, int in_count) {
      AppendResampled(swr.get(), in, in_count, chapter);
    };
    bool draining = false;
    while (!chapter_first || *chapter_first + static_cast<int64_t>(chapter.size()) < end) {
      rc = avcodec_receive_frame(decoder.get(), frame.get());
      if (rc == 0) {
        if (!chapter_first) {
          const int64_t pts = frame->best_effort_timestamp != AV_NOPTS_VALUE
                                  ? frame->best_effort_timestamp
                                  : frame->pts;
          const double t =
              chapter_start_s + (pts == AV_NOPTS_VALUE ? 0.0 : (pts - start_pts) * time_base_s);
          chapter_first = std::llround(t * sample_rate);
        }
        convert(const_cast<const uint8_t**>(frame->extended_data), frame->nb_samples);
        av_frame_unref(frame.get());
        continue;
      }
      if (rc == AVERROR_EOF || draining) break;
      rc = av_read_frame(format, packet.get());
      if (rc < 0) {
        avcodec_send_packet(decoder.get(), nullptr);
        draining = true;
        continue;
      }
      if (packet->stream_index == as && !(packet->flags & AV_PKT_FLAG_CORRUPT)) {
        avcodec_send_packet(decoder.get(), packet.get());  // a bad packet is skipped
      }
      av_packet_unref(packet.get());
    }
    convert(nullptr, 0);  // flush the resampler's delay
    if (chapter_first) {
      for (size_t i = 0; i < chapter.size(); ++i) {
        const int64_t n = *chapter_first + static_cast<int64_t>(i);
        if (n < first || n >= end) continue;
        const size_t at = static_cast<size_t>(n - first);
        if (at >= samples.size()) samples.resize(at + 1, 0.0f);  // gaps stay silent
        samples[at] = chapter[i];
      }
    }
    chapter_start_s = chapter_end_s;
  }
  return samples;
}

}  // namespace reefmesh
