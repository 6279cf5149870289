#include "io/video_writer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <vector>

extern "C" {
#include <libavformat/avformat.h>
}

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("reefmesh_video_writer_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

cv::Mat Frame(int i, int w, int h) {
  cv::Mat f(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      f.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uint8_t>((x + 3 * i) % 256), static_cast<uint8_t>(y % 256),
                    static_cast<uint8_t>(((x / 16 + y / 16) % 2) * 200 + 20));
    }
  }
  return f;
}

struct AudioInfo {
  bool present = false;
  std::string codec;
  int sample_rate = 0, channels = 0;
  double duration_s = 0;
};

AudioInfo ProbeAudio(const std::string& path) {
  AudioInfo info;
  AVFormatContext* ctx = nullptr;
  if (avformat_open_input(&ctx, path.c_str(), nullptr, nullptr) < 0) return info;
  avformat_find_stream_info(ctx, nullptr);
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    const AVStream* s = ctx->streams[i];
    if (s->codecpar->codec_type != AVMEDIA_TYPE_AUDIO) continue;
    info.present = true;
    info.codec = avcodec_get_name(s->codecpar->codec_id);
    info.sample_rate = s->codecpar->sample_rate;
    info.channels = s->codecpar->ch_layout.nb_channels;
    info.duration_s = s->duration * av_q2d(s->time_base);
  }
  avformat_close_input(&ctx);
  return info;
}

TEST(VideoWriterTest, RoundTripFramesSizeFpsAndAudio) {
  const fs::path dir = FreshDir("roundtrip");
  const std::string path = (dir / "v.mp4").string();
  VideoWriterOptions o;
  o.width = 320;
  o.height = 240;
  o.crf = 12;
  {
    VideoWriter w(path, o);
    for (int i = 0; i < 45; ++i) {
      w.WriteFrame(Frame(i, 320, 240));
      std::vector<float> tone(1600);
      for (size_t k = 0; k < tone.size(); ++k) {
        tone[k] = 0.3f * static_cast<float>(
                             std::sin(2 * std::numbers::pi * 440 * (i * 1600 + k) / 48000.0));
      }
      w.WriteAudio(tone);
    }
    EXPECT_FALSE(fs::exists(path));  // only the temporary file until Close
    w.Close();
  }
  ASSERT_TRUE(fs::exists(path));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}),
            1);  // no temp left

  cv::VideoCapture cap(path);
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(cap.get(cv::CAP_PROP_FRAME_WIDTH), 320);
  EXPECT_EQ(cap.get(cv::CAP_PROP_FRAME_HEIGHT), 240);
  EXPECT_NEAR(cap.get(cv::CAP_PROP_FPS), 30.0, 1e-6);
  EXPECT_EQ(cap.get(cv::CAP_PROP_FRAME_COUNT), 45);
  cv::Mat f;
  int n = 0;
  double worst_psnr = 1e9;
  while (cap.read(f)) {
    worst_psnr = std::min(worst_psnr, cv::PSNR(f, Frame(n, 320, 240)));
    ++n;
  }
  EXPECT_EQ(n, 45);
  EXPECT_GT(worst_psnr, 30.0);  // the frames are the ones written, in order

  const AudioInfo audio = ProbeAudio(path);
  EXPECT_TRUE(audio.present);
  EXPECT_EQ(audio.codec, "aac");
  EXPECT_EQ(audio.sample_rate, 48000);
  EXPECT_EQ(audio.channels, 1);
  EXPECT_NEAR(audio.duration_s, 1.5, 0.05);
}

TEST(VideoWriterTest, NoAudioTrackWhenDisabled) {
  const fs::path dir = FreshDir("silent");
  const std::string path = (dir / "v.mp4").string();
  VideoWriterOptions o;
  o.width = 64;
  o.height = 48;
  o.audio = false;
  VideoWriter w(path, o);
  for (int i = 0; i < 5; ++i) w.WriteFrame(Frame(i, 64, 48));
  EXPECT_THROW(w.WriteAudio(std::vector<float>(10)), InputError);
  w.Close();
  EXPECT_FALSE(ProbeAudio(path).present);
  EXPECT_EQ(cv::VideoCapture(path).get(cv::CAP_PROP_FRAME_COUNT), 5);
}

TEST(VideoWriterTest, SameInputGivesIdenticalBytes) {
  const fs::path dir = FreshDir("bytes");
  // The process's first file with audio may differ (see video_writer.h): compare the next two.
  for (const char* name : {"first.mp4", "a.mp4", "b.mp4"}) {
    VideoWriterOptions o;
    o.width = 96;
    o.height = 64;
    VideoWriter w((dir / name).string(), o);
    for (int i = 0; i < 10; ++i) {
      w.WriteFrame(Frame(i, 96, 64));
      w.WriteAudio(std::vector<float>(1600, 0.01f * i));
    }
    w.Close();
  }
  const auto read = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  EXPECT_TRUE(read(dir / "a.mp4") == read(dir / "b.mp4"));
}

TEST(VideoWriterTest, BadInputThrowsAndAbandonedFileIsRemoved) {
  const fs::path dir = FreshDir("bad");
  VideoWriterOptions odd;
  odd.width = 65;
  EXPECT_THROW(VideoWriter((dir / "odd.mp4").string(), odd), InputError);
  {
    VideoWriterOptions o;
    o.width = 64;
    o.height = 48;
    VideoWriter w((dir / "x.mp4").string(), o);
    EXPECT_THROW(w.WriteFrame(cv::Mat(48, 64, CV_8UC1)), InputError);
    EXPECT_THROW(w.WriteFrame(cv::Mat(40, 64, CV_8UC3)), InputError);
  }  // destroyed without Close
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 0);
}

}  // namespace
}  // namespace reefmesh
