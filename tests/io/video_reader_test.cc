#include "io/video_reader.h"

#include <gtest/gtest.h>

#include <deque>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "../sync/test_media.h"

namespace reefmesh {
namespace {

namespace fs = std::filesystem;
using testing::PanningFrame;
using testing::RandomTexture;
using testing::TestVideoSpec;
using testing::WriteTestVideo;

constexpr int kWidth = 96, kHeight = 64, kFrames = 40;

class VideoReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("video_reader_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    texture_ = RandomTexture(kWidth + 2 * kFrames + 40, kHeight + 40, 7);
    for (int i = 0; i < kFrames; ++i) frames_.push_back(PanningFrame(texture_, kWidth, kHeight, i));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  static std::vector<VideoFrame> ReadAll(const std::vector<std::string>& paths) {
    VideoReader reader(paths);
    std::vector<VideoFrame> out;
    VideoFrame f;
    while (reader.Read(&f)) out.push_back({f.index, f.time_s, f.image.clone()});
    return out;
  }

  fs::path dir_;
  cv::Mat texture_;
  std::vector<cv::Mat> frames_;
};

TEST_F(VideoReaderTest, DecodesConstantRateFileInPresentationOrder) {
  WriteTestVideo(Path("cfr.mp4"), frames_, {});
  VideoReader reader({Path("cfr.mp4")});
  EXPECT_EQ(reader.info().width, kWidth);
  EXPECT_EQ(reader.info().height, kHeight);
  EXPECT_NEAR(reader.info().fps, 30.0, 1e-9);
  EXPECT_NEAR(reader.info().duration_s, kFrames / 30.0, 1e-3);
  EXPECT_FALSE(reader.info().has_audio);
  const auto decoded = ReadAll({Path("cfr.mp4")});
  ASSERT_EQ(decoded.size(), size_t(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    EXPECT_EQ(decoded[i].index, i);
    EXPECT_NEAR(decoded[i].time_s, i / 30.0, 1e-9);
    ASSERT_EQ(decoded[i].image.type(), CV_8UC3);
    ASSERT_EQ(decoded[i].image.size(), cv::Size(kWidth, kHeight));
    // B-frames reorder packets: each decoded frame must be its own source frame, not a neighbour.
    EXPECT_GT(cv::PSNR(decoded[i].image, frames_[i]), 30.0) << "frame " << i;
    if (i > 0) {
      EXPECT_LT(cv::PSNR(decoded[i].image, frames_[i - 1]), 25.0) << "frame " << i;
    }
  }
}

// Decoded pictures stay in the decoder's format until asked: their BGR must be Read()'s to the
// bit, in video-range MPEG-4 (yuv420p) and full-range Motion JPEG (yuvj420p), after a seek too,
// and a picture must outlive its reader.
TEST_F(VideoReaderTest, DecodedPicturesGiveTheSamePixelsAsRead) {
  std::vector<cv::Mat> tinted;  // colours, so that the chroma planes matter
  for (const cv::Mat& f : frames_) {
    cv::Mat t;
    f.convertTo(t, CV_8UC3);
    cv::multiply(t, cv::Scalar(0.5, 0.8, 1.0), t);
    cv::add(t, cv::Scalar(40, 10, 0), t);
    tinted.push_back(t);
  }
  for (const bool full_range : {false, true}) {
    SCOPED_TRACE(full_range ? "full-range MJPEG" : "video-range MPEG-4");
    TestVideoSpec spec;
    spec.full_range_mjpeg = full_range;
    const std::string path = Path(full_range ? "full.mkv" : "video.mp4");
    WriteTestVideo(path, tinted, spec);
    std::vector<DecodedPicture> kept;
    std::vector<cv::Mat> kept_bgr;
    for (const double start_s : {0.0, 13 / 30.0}) {
      VideoReader a({path}), b({path});
      a.Seek(start_s);
      b.Seek(start_s);
      VideoFrame f;
      DecodedFrame d;
      int n = 0;
      cv::Mat bgr;
      while (a.Read(&f)) {
        ASSERT_TRUE(n % 2 == 0 ? b.ReadDecoded(&d) : b.ReadDecoded(&d, &bgr));
        EXPECT_EQ(d.index, f.index);
        EXPECT_EQ(d.time_s, f.time_s);
        EXPECT_EQ(d.picture.width(), kWidth);
        EXPECT_EQ(d.picture.height(), kHeight);
        EXPECT_EQ(cv::norm(d.picture.ToBgr(), f.image, cv::NORM_INF), 0.0) << f.index;
        if (n % 2 == 1) EXPECT_EQ(cv::norm(bgr, f.image, cv::NORM_INF), 0.0) << f.index;
        if (n++ % 10 == 0) {
          kept.push_back(d.picture);
          kept_bgr.push_back(f.image.clone());
        }
      }
      EXPECT_FALSE(b.ReadDecoded(&d));
      EXPECT_GE(n, kFrames / 2);
    }
    for (size_t i = 0; i < kept.size(); ++i) {  // the readers are gone
      EXPECT_EQ(cv::norm(kept[i].ToBgr(), kept_bgr[i], cv::NORM_INF), 0.0) << i;
    }
  }
  EXPECT_TRUE(DecodedPicture().empty());
  EXPECT_TRUE(DecodedPicture().ToBgr().empty());
}

TEST_F(VideoReaderTest, VariableFrameRateTimesFollowPts) {
  TestVideoSpec spec;
  int64_t t = 0;
  for (int i = 0; i < kFrames; ++i) {
    spec.pts_ms.push_back(t);
    t += (i % 3 == 0) ? 80 : 20;  // bursts and gaps: far from index / fps
  }
  WriteTestVideo(Path("vfr.mp4"), frames_, spec);
  const auto decoded = ReadAll({Path("vfr.mp4")});
  ASSERT_EQ(decoded.size(), size_t(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    EXPECT_EQ(decoded[i].index, i);
    EXPECT_NEAR(decoded[i].time_s, spec.pts_ms[i] / 1000.0, 1e-6) << "frame " << i;
    EXPECT_GT(cv::PSNR(decoded[i].image, frames_[i]), 30.0) << "frame " << i;
  }
}

// The pictures a caller keeps (the source keeps its selection window) live in buffers of the
// reader's own, reused across chapters: every kept picture of three joined chapters, taken while
// later ones were decoded, must still show its own frame, and release its buffer for reuse only
// when dropped (a sliding window of 8 over the stream).
TEST_F(VideoReaderTest, KeptPicturesSurviveChapterChangesAndBufferReuse) {
  const std::vector<std::string> chapters = {Path("GH010001.MP4"), Path("GH020001.MP4"),
                                             Path("GH030001.MP4")};
  WriteTestVideo(chapters[0], {frames_.begin(), frames_.begin() + 13}, {});
  WriteTestVideo(chapters[1], {frames_.begin() + 13, frames_.begin() + 26}, {});
  WriteTestVideo(chapters[2], {frames_.begin() + 26, frames_.end()}, {});
  const auto expected = ReadAll(chapters);
  VideoReader reader(chapters);
  DecodedFrame d;
  std::vector<DecodedPicture> all;
  std::deque<DecodedPicture> window;
  while (reader.ReadDecoded(&d)) {
    const size_t i = all.size();
    ASSERT_LT(i, expected.size());
    all.push_back(i % 3 == 0 ? d.picture : DecodedPicture());  // every third kept to the end
    window.push_back(d.picture);
    if (window.size() > 8) window.pop_front();
    for (size_t k = 0; k < window.size(); ++k) {  // the window's pictures are still their frames
      const size_t frame = i + 1 - window.size() + k;
      ASSERT_EQ(cv::norm(window[k].ToBgr(), expected[frame].image, cv::NORM_INF), 0.0)
          << "frame " << frame << " while reading " << i;
    }
  }
  ASSERT_EQ(all.size(), expected.size());
  for (size_t i = 0; i < all.size(); i += 3) {
    EXPECT_EQ(cv::norm(all[i].ToBgr(), expected[i].image, cv::NORM_INF), 0.0) << "frame " << i;
  }
}

TEST_F(VideoReaderTest, ChaptersSplitAtNonKeyframeJoinLikeTheWholeFile) {
  constexpr int kSplit = 17;  // GOP is 12: not a keyframe of the whole file
  WriteTestVideo(Path("whole.mp4"), frames_, {});
  WriteTestVideo(Path("GH010001.MP4"), {frames_.begin(), frames_.begin() + kSplit}, {});
  WriteTestVideo(Path("GH020001.MP4"), {frames_.begin() + kSplit, frames_.end()}, {});
  const auto whole = ReadAll({Path("whole.mp4")});
  const std::vector<std::string> chapters = {Path("GH010001.MP4"), Path("GH020001.MP4")};
  VideoReader reader(chapters);
  EXPECT_EQ(reader.info().chapters, 2);
  EXPECT_NEAR(reader.info().duration_s, kFrames / 30.0, 1e-3);
  const auto joined = ReadAll(chapters);
  ASSERT_EQ(joined.size(), whole.size());
  for (size_t i = 0; i < whole.size(); ++i) {
    EXPECT_EQ(joined[i].index, whole[i].index);
    EXPECT_NEAR(joined[i].time_s, whole[i].time_s, 1e-9) << "frame " << i;
    EXPECT_GT(cv::PSNR(joined[i].image, whole[i].image), 30.0) << "frame " << i;
    EXPECT_GT(cv::PSNR(joined[i].image, frames_[i]), 30.0) << "frame " << i;
  }
}

TEST_F(VideoReaderTest, TruncatedFileEndsCleanlyWithTheFramesBeforeTheCut) {
  TestVideoSpec spec;
  spec.faststart = true;  // index first, as a camera that died mid-file leaves no index at the end
  WriteTestVideo(Path("full.mp4"), frames_, spec);
  const auto size = fs::file_size(Path("full.mp4"));
  fs::copy_file(Path("full.mp4"), Path("cut.mp4"));
  fs::resize_file(Path("cut.mp4"), size * 6 / 10);
  VideoReader reader({Path("cut.mp4")});
  std::vector<VideoFrame> decoded;
  VideoFrame f;
  while (reader.Read(&f)) decoded.push_back({f.index, f.time_s, f.image.clone()});
  EXPECT_FALSE(reader.Read(&f));                // stays at the end
  EXPECT_GE(reader.info().corrupt_packets, 1);  // the packet the cut went through
  EXPECT_GE(decoded.size(), size_t(kFrames / 3));
  EXPECT_LT(decoded.size(), size_t(kFrames));
  for (size_t i = 0; i < decoded.size(); ++i) {
    EXPECT_EQ(decoded[i].index, int64_t(i));
    EXPECT_NEAR(decoded[i].time_s, i / 30.0, 1e-9);
    EXPECT_GT(cv::PSNR(decoded[i].image, frames_[i]), 30.0) << "frame " << i;
  }
}

void ExpectInputErrorNaming(const std::vector<std::string>& paths, const std::string& name) {
  try {
    VideoReader reader(paths);
    FAIL() << "no InputError for " << name;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

TEST_F(VideoReaderTest, BadFilesGiveInputErrorNamingThem) {
  ExpectInputErrorNaming({Path("missing.mp4")}, "missing.mp4");
  std::ofstream(Path("empty.mp4")).close();
  ExpectInputErrorNaming({Path("empty.mp4")}, "empty.mp4");
  std::ofstream(Path("text.mp4")) << "this is not a video file at all\n";
  ExpectInputErrorNaming({Path("text.mp4")}, "text.mp4");
  ExpectInputErrorNaming({}, "empty chapter list");
  EXPECT_THROW(ReadAudioMono({Path("missing.mp4")}, 8000), InputError);
}

TEST_F(VideoReaderTest, ChaptersOfDifferentSizeOrRateAreRejected) {
  WriteTestVideo(Path("a.mp4"), frames_, {});
  std::vector<cv::Mat> small;
  for (const cv::Mat& f : frames_)
    small.push_back(f(cv::Rect(0, 0, kWidth / 2, kHeight / 2)).clone());
  WriteTestVideo(Path("small.mp4"), small, {});
  ExpectInputErrorNaming({Path("a.mp4"), Path("small.mp4")}, "small.mp4");
  TestVideoSpec fast;
  fast.fps = 60;
  WriteTestVideo(Path("fast.mp4"), frames_, fast);
  ExpectInputErrorNaming({Path("a.mp4"), Path("fast.mp4")}, "fast.mp4");
}

TEST_F(VideoReaderTest, ReadsAudioMonoResampledAndJoined) {
  constexpr int kRate = 16000, kAnalysisRate = 8000;
  constexpr double kToneHz = 440;
  TestVideoSpec spec;
  spec.audio_rate = kRate;
  for (int n = 0; n < kFrames * kRate / 30; ++n) {
    spec.audio.push_back(0.5f * std::sin(2 * M_PI * kToneHz * n / kRate));
  }
  WriteTestVideo(Path("tone.mp4"), frames_, spec);
  VideoReader reader({Path("tone.mp4")});
  EXPECT_TRUE(reader.info().has_audio);
  EXPECT_EQ(reader.info().audio_sample_rate, kRate);
  const std::vector<float> one = ReadAudioMono({Path("tone.mp4")}, kAnalysisRate);
  const double expected = kFrames / 30.0 * kAnalysisRate;
  EXPECT_NEAR(double(one.size()), expected, 0.05 * expected);
  // Frequency from upward zero crossings in the steady middle part.
  int crossings = 0;
  const size_t begin = one.size() / 4, end = 3 * one.size() / 4;
  for (size_t n = begin + 1; n < end; ++n) crossings += one[n - 1] < 0 && one[n] >= 0;
  EXPECT_NEAR(crossings / (double(end - begin) / kAnalysisRate), kToneHz, 5.0);
  const std::vector<float> two = ReadAudioMono({Path("tone.mp4"), Path("tone.mp4")}, kAnalysisRate);
  EXPECT_NEAR(double(two.size()), 2.0 * one.size(), 2.0);

  WriteTestVideo(Path("silent.mp4"), frames_, {});
  EXPECT_TRUE(ReadAudioMono({Path("silent.mp4")}, kAnalysisRate).empty());
  EXPECT_TRUE(ReadAudioMono({Path("tone.mp4"), Path("silent.mp4")}, kAnalysisRate).empty());
}

TEST_F(VideoReaderTest, ParsesChapterLists) {
  EXPECT_EQ(ParseChapterList("a.MP4, b.MP4"), (std::vector<std::string>{"a.MP4", "b.MP4"}));
  EXPECT_EQ(ParseChapterList("only.mp4"), (std::vector<std::string>{"only.mp4"}));
  std::ofstream(Path("chapters.txt"))
      << "# left camera\nGH010001.MP4\n\n  GH020001.MP4  # second\n/abs/GH030001.MP4\n";
  EXPECT_EQ(
      ParseChapterList(Path("chapters.txt")),
      (std::vector<std::string>{Path("GH010001.MP4"), Path("GH020001.MP4"), "/abs/GH030001.MP4"}));
  std::ofstream(Path("none.txt")) << "# nothing\n";
  EXPECT_THROW(ParseChapterList(Path("none.txt")), InputError);
  EXPECT_THROW(ParseChapterList(" , "), InputError);
}

// Frames from a seek to start_s to the end, as Read returns them; *dropped: frames the seek
// decoded before the first one returned.
std::vector<VideoFrame> ReadFrom(const std::vector<std::string>& paths, double start_s,
                                 SeekMethod* method, int64_t* dropped = nullptr) {
  VideoReader reader(paths);
  *method = reader.Seek(start_s);
  if (dropped) *dropped = reader.info().frames_decoded - 1;
  std::vector<VideoFrame> out;
  VideoFrame f;
  while (reader.Read(&f)) out.push_back({f.index, f.time_s, f.image.clone()});
  return out;
}

// The frames of `all` (sequential decoding) from the first at or after start_s: a seek must
// give exactly these, with the same indices, times and pixels.
void ExpectSameAsSequentialFrom(const std::vector<VideoFrame>& all, double start_s,
                                const std::vector<VideoFrame>& seeked) {
  size_t first = 0;
  while (first < all.size() && all[first].time_s < start_s - kSeekTimeTolerance_s) ++first;
  ASSERT_EQ(seeked.size(), all.size() - first) << "start " << start_s;
  for (size_t i = 0; i < seeked.size(); ++i) {
    const VideoFrame& want = all[first + i];
    EXPECT_EQ(seeked[i].index, want.index) << "start " << start_s << " frame " << i;
    EXPECT_NEAR(seeked[i].time_s, want.time_s, 1e-9) << "start " << start_s << " frame " << i;
    // Decoding from a keyframe reproduces the sequentially decoded pixels exactly.
    EXPECT_EQ(cv::norm(seeked[i].image, want.image, cv::NORM_INF), 0.0)
        << "start " << start_s << " frame " << i;
  }
}

TEST_F(VideoReaderTest, SeekGivesTheFramesIndicesAndTimesOfSequentialDecoding) {
  WriteTestVideo(Path("cfr.mp4"), frames_, {});  // GOP 12 with B-frames
  const auto all = ReadAll({Path("cfr.mp4")});
  ASSERT_EQ(all.size(), size_t(kFrames));
  EXPECT_TRUE(VideoReader({Path("cfr.mp4")}).info().constant_rate_index);
  // A keyframe, frames just after and before one, a time between frames, the last frame.
  constexpr int kGop = 12;
  for (double start_s : {12 / 30.0, 13 / 30.0, 23 / 30.0, 17.5 / 30.0, 0.9, 39 / 30.0}) {
    SeekMethod method = SeekMethod::kNone;
    int64_t dropped = -1;
    const auto seeked = ReadFrom({Path("cfr.mp4")}, start_s, &method, &dropped);
    EXPECT_EQ(method, SeekMethod::kKeyframe) << start_s;
    ExpectSameAsSequentialFrom(all, start_s, seeked);
    ASSERT_FALSE(seeked.empty());
    const int64_t first = std::lround(std::ceil(start_s * 30 - 1e-6));
    EXPECT_EQ(seeked.front().index, first);
    // Only the frames from the keyframe before the start were decoded, not the whole file.
    EXPECT_LE(dropped, first % kGop) << start_s;
  }
  SeekMethod method = SeekMethod::kKeyframe;
  EXPECT_EQ(ReadFrom({Path("cfr.mp4")}, 0.0, &method).size(), size_t(kFrames));
  EXPECT_EQ(method, SeekMethod::kNone);
  EXPECT_TRUE(ReadFrom({Path("cfr.mp4")}, 5.0, &method).empty());  // past the end
}

TEST_F(VideoReaderTest, SeekAfterReadingRepositionsBothWays) {
  WriteTestVideo(Path("cfr.mp4"), frames_, {});
  const auto all = ReadAll({Path("cfr.mp4")});
  VideoReader reader({Path("cfr.mp4")});
  VideoFrame f;
  for (int i = 0; i < 30; ++i) ASSERT_TRUE(reader.Read(&f));
  reader.Seek(5 / 30.0);  // backwards
  ASSERT_TRUE(reader.Read(&f));
  EXPECT_EQ(f.index, 5);
  EXPECT_EQ(cv::norm(f.image, all[5].image, cv::NORM_INF), 0.0);
  reader.Seek(26 / 30.0);  // forwards
  ASSERT_TRUE(reader.Read(&f));
  EXPECT_EQ(f.index, 26);
  ASSERT_TRUE(reader.Read(&f));
  EXPECT_EQ(f.index, 27);
  EXPECT_EQ(cv::norm(f.image, all[27].image, cv::NORM_INF), 0.0);
}

TEST_F(VideoReaderTest, SeekIntoALaterChapterNumbersFramesAcrossChapters) {
  constexpr int kSplit = 17;
  WriteTestVideo(Path("GH010001.MP4"), {frames_.begin(), frames_.begin() + kSplit}, {});
  WriteTestVideo(Path("GH020001.MP4"), {frames_.begin() + kSplit, frames_.end()}, {});
  const std::vector<std::string> chapters = {Path("GH010001.MP4"), Path("GH020001.MP4")};
  const auto all = ReadAll(chapters);
  ASSERT_EQ(all.size(), size_t(kFrames));
  for (double start_s : {10 / 30.0, 16 / 30.0, kSplit / 30.0, 31 / 30.0}) {
    SeekMethod method = SeekMethod::kNone;
    const auto seeked = ReadFrom(chapters, start_s, &method);
    EXPECT_EQ(method, SeekMethod::kKeyframe) << start_s;
    ExpectSameAsSequentialFrom(all, start_s, seeked);
  }
}

TEST_F(VideoReaderTest, SeekInAVariableRateFileDecodesFromTheStart) {
  TestVideoSpec spec;
  int64_t t = 0;
  for (int i = 0; i < kFrames; ++i) {
    spec.pts_ms.push_back(t);
    t += (i % 3 == 0) ? 80 : 20;
  }
  WriteTestVideo(Path("vfr.mp4"), frames_, spec);
  const auto all = ReadAll({Path("vfr.mp4")});
  EXPECT_FALSE(VideoReader({Path("vfr.mp4")}).info().constant_rate_index);
  for (double start_s : {0.3, 0.61, 1.0}) {
    SeekMethod method = SeekMethod::kNone;
    const auto seeked = ReadFrom({Path("vfr.mp4")}, start_s, &method);
    EXPECT_EQ(method, SeekMethod::kDecode);
    ExpectSameAsSequentialFrom(all, start_s, seeked);
    // index / fps is far from the time here: the index is the sequential one, not time * fps.
    ASSERT_FALSE(seeked.empty());
    EXPECT_NE(seeked.front().index, std::lround(std::ceil(seeked.front().time_s * 30)));
  }
}

TEST_F(VideoReaderTest, AudioOfASpanIsThatPartOfTheWholeTrack) {
  constexpr int kRate = 16000, kAnalysisRate = 8000;
  TestVideoSpec spec;
  spec.audio_rate = kRate;
  std::mt19937 random(3);
  std::normal_distribution<float> noise(0.0f, 0.2f);
  for (int n = 0; n < kFrames * kRate / 30; ++n) spec.audio.push_back(noise(random));
  WriteTestVideo(Path("noise.mp4"), frames_, spec);
  const std::vector<float> whole = ReadAudioMono({Path("noise.mp4")}, kAnalysisRate);
  const TimeSpan span{0.4, 1.0};
  const std::vector<float> part = ReadAudioMonoSpan({Path("noise.mp4")}, kAnalysisRate, span);
  ASSERT_EQ(part.size(), size_t(std::llround((span.end_s - span.start_s) * kAnalysisRate)));
  // The decoder restarts at the seek (its first frame lacks the previous one's overlap): compare
  // from 0.1 s in. White noise: only the right alignment correlates.
  const int skip = kAnalysisRate / 10;
  const int offset = std::lround(span.start_s * kAnalysisRate);
  auto correlation = [&](int lag) {
    double xy = 0, xx = 0, yy = 0;
    for (size_t i = skip; i < part.size(); ++i) {
      const double x = part[i], y = whole[offset + lag + i];
      xy += x * y;
      xx += x * x;
      yy += y * y;
    }
    return xy / std::sqrt(xx * yy);
  };
  EXPECT_GT(correlation(0), 0.95);
  EXPECT_LT(std::abs(correlation(2)), 0.5);
  EXPECT_LT(std::abs(correlation(-2)), 0.5);
  // Two chapters: the span crosses the join.
  const std::vector<float> two =
      ReadAudioMonoSpan({Path("noise.mp4"), Path("noise.mp4")}, kAnalysisRate, {1.2, 1.5});
  EXPECT_NEAR(double(two.size()), 0.3 * kAnalysisRate, 2.0);
  WriteTestVideo(Path("silent.mp4"), frames_, {});
  EXPECT_TRUE(ReadAudioMonoSpan({Path("silent.mp4")}, kAnalysisRate, span).empty());
}

TEST(VideoReaderOptionsTest, CheckNamesKeyAndValue) {
  VideoReaderOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.decode_threads = 0;
  EXPECT_NE(options.Check().message().find("decode_threads = 0"), std::string::npos);
}

}  // namespace
}  // namespace reefmesh
