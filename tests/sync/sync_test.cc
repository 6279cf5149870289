#include "sync/sync.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "io/video_reader.h"
#include "test_media.h"

namespace reefmesh {
namespace {

namespace fs = std::filesystem;
constexpr int kRate = 8000;
constexpr double kFps = 30.0;

// Dive sound heard by both cameras: random clicks (decaying noise bursts) over a quiet
// broadband background.
std::vector<float> DiveSound(size_t samples, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss(0.f, 1.f);
  std::exponential_distribution<double> gap(1.0 / (0.3 * kRate));  // a click every ~0.3 s
  std::vector<float> s(samples);
  for (float& x : s) x = 0.05f * gauss(rng);
  for (double at = gap(rng); at < samples; at += gap(rng)) {
    const float amplitude = 0.2f + 0.8f * std::uniform_real_distribution<float>(0, 1)(rng);
    for (int k = 0; k < kRate / 50 && at + k < samples; ++k) {
      s[size_t(at) + k] += amplitude * std::exp(-k / (kRate / 400.0f)) * gauss(rng);
    }
  }
  return s;
}

// Camera track: gain times the source plus the camera's own noise. `source_at(n)` gives the
// source sample this camera records as its sample n.
template <typename F>
std::vector<float> CameraTrack(size_t samples, F source_at, float gain, float noise,
                               uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss(0.f, noise);
  std::vector<float> out(samples);
  for (size_t n = 0; n < samples; ++n) out[n] = gain * source_at(n) + gauss(rng);
  return out;
}

SyncOptions AudioOptions() {
  SyncOptions o;
  o.window_s = 10;
  o.window_step_s = 10;
  return o;
}

class AudioOffsetTest : public ::testing::TestWithParam<int> {};

TEST_P(AudioOffsetTest, GccPhatFindsKnownOffsetDespiteGainAndNoise) {
  const int offset_frames = GetParam();
  const size_t samples = 30 * kRate;
  const size_t pad = 3 * kRate;
  const std::vector<float> source = DiveSound(samples + 2 * pad, 11);
  // Right frame j shows left frame j + offset: right sample n hears left sample n + D.
  const int64_t d = std::llround(offset_frames * kRate / kFps);
  const auto left = CameraTrack(
      samples, [&](size_t n) { return source[pad + n]; }, 1.0f, 0.05f, 1);
  const auto right = CameraTrack(
      samples, [&](size_t n) { return source[pad + n + d]; }, 0.3f, 0.03f, 2);
  const SyncResult sync = EstimateAudioSync(left, right, kRate, kFps, AudioOptions());
  EXPECT_EQ(sync.method, SyncMethod::kAudio);
  EXPECT_EQ(sync.offset_frames, offset_frames);
  ASSERT_EQ(sync.windows.size(), 3u);
  for (const SyncWindow& w : sync.windows) EXPECT_EQ(w.offset_frames, offset_frames);
  EXPECT_GT(sync.confidence, 0.5);
  RecordProperty("confidence", std::to_string(sync.confidence));
  EXPECT_EQ(OffsetAt(sync, 17.0), offset_frames);
}

INSTANTIATE_TEST_SUITE_P(Offsets, AudioOffsetTest, ::testing::Values(-45, 0, 17, 60));

TEST(AudioSyncTest, FollowsClockDriftWindowByWindow) {
  // The right clock runs fast by 1/600: the offset grows by 3 frames per minute (a strong drift,
  // so that a one-minute test sees it; real cameras drift ~1 frame per few minutes).
  constexpr double kDrift = 1.0 / 600;
  constexpr int kStartOffset = 10;
  const size_t samples = 60 * kRate;
  const size_t pad = 3 * kRate;
  const std::vector<float> source = DiveSound(samples + 2 * pad + samples / 500, 5);
  const double d0 = kStartOffset * kRate / kFps;
  auto at = [&](double x) {
    const size_t i = size_t(x);
    const double f = x - i;
    return float((1 - f) * source[i] + f * source[i + 1]);
  };
  const auto left = CameraTrack(
      samples, [&](size_t n) { return source[pad + n]; }, 1.0f, 0.05f, 3);
  const auto right = CameraTrack(
      samples, [&](size_t n) { return at(pad + n * (1 + kDrift) + d0); }, 0.5f, 0.05f, 4);
  SyncOptions options;
  options.window_s = 6;
  options.window_step_s = 6;
  const SyncResult sync = EstimateAudioSync(left, right, kRate, kFps, options);
  for (const SyncWindow& w : sync.windows) {
    RecordProperty("window_" + std::to_string(int(w.left_time_s)),
                   std::to_string(w.offset_frames) + " @ " + std::to_string(w.confidence));
  }
  ASSERT_EQ(sync.windows.size(), 10u);
  auto expected = [&](double t) { return kStartOffset + t * kDrift * kFps; };
  for (const SyncWindow& w : sync.windows) {
    EXPECT_NEAR(w.offset_frames, expected(w.left_time_s), 0.6) << "window at " << w.left_time_s;
  }
  EXPECT_GE(sync.windows.back().offset_frames - sync.windows.front().offset_frames, 2);
  EXPECT_NEAR(OffsetAt(sync, 45.0), expected(45.0), 0.6);
}

TEST(AudioSyncTest, UnrelatedTracksGiveLowConfidence) {
  const size_t samples = 20 * kRate;
  const auto a = DiveSound(samples, 1), b = DiveSound(samples, 2);
  const SyncResult sync = EstimateAudioSync(a, b, kRate, kFps, AudioOptions());
  EXPECT_LT(sync.confidence, 0.3);
  RecordProperty("confidence", std::to_string(sync.confidence));
}

TEST(AudioSyncTest, RejectsBadInput) {
  std::vector<float> a(kRate * 5, 0.f);
  SyncOptions bad = AudioOptions();
  bad.window_s = 0;
  EXPECT_THROW(EstimateAudioSync(a, a, kRate, kFps, bad), InputError);
  EXPECT_THROW(EstimateAudioSync(a, a, kRate, 0.0, AudioOptions()), InputError);
  const SyncResult tiny = EstimateAudioSync({0.f, 1.f}, {0.f, 1.f}, kRate, kFps, AudioOptions());
  EXPECT_TRUE(tiny.windows.empty());
  EXPECT_EQ(tiny.confidence, 0.0);
  EXPECT_FALSE(tiny.note.empty());
}

TEST(OffsetAtTest, InterpolatesLinearlyAndClampsOutside) {
  SyncResult sync;
  sync.offset_frames = 5;
  EXPECT_EQ(OffsetAt(sync, 100.0), 5);  // no windows
  sync.windows = {{10.0, 5, 1.0}, {70.0, 8, 1.0}};
  EXPECT_EQ(OffsetAt(sync, 0.0), 5);
  EXPECT_EQ(OffsetAt(sync, 10.0), 5);
  EXPECT_EQ(OffsetAt(sync, 25.0), 6);  // 5.75
  EXPECT_EQ(OffsetAt(sync, 40.0), 7);  // 6.5 rounds away from zero
  EXPECT_EQ(OffsetAt(sync, 69.0), 8);
  EXPECT_EQ(OffsetAt(sync, 500.0), 8);
}

TEST(SyncResultTest, ToJsonHasMethodOffsetWindowsConfidenceNote) {
  SyncResult sync;
  sync.method = SyncMethod::kVisual;
  sync.offset_frames = -3;
  sync.confidence = 0.75;
  sync.note = "no audio in right.mp4: visual sync";
  sync.windows = {{1.5, -3, 0.75}};
  const nlohmann::json j = sync.ToJson();
  EXPECT_EQ(j["method"], "visual");
  EXPECT_EQ(j["offset_frames"], -3);
  EXPECT_DOUBLE_EQ(j["confidence"].get<double>(), 0.75);
  EXPECT_EQ(j["note"], sync.note);
  ASSERT_EQ(j["windows"].size(), 1u);
  EXPECT_DOUBLE_EQ(j["windows"][0]["left_time_s"].get<double>(), 1.5);
  EXPECT_EQ(j["windows"][0]["offset_frames"], -3);
}

TEST(SyncOptionsTest, CheckNamesKeyAndValue) {
  SyncOptions o;
  EXPECT_TRUE(o.Check().ok());
  o.max_offset_frames = -1;
  EXPECT_NE(o.Check().message().find("max_offset_frames = -1"), std::string::npos);
  o = SyncOptions();
  o.visual.frames_per_window = 0;
  EXPECT_NE(o.Check().message().find("visual.frames_per_window = 0"), std::string::npos);
  EXPECT_EQ(EnumFromString<SyncMethod>("visual"), SyncMethod::kVisual);
}

// A tiny stereo dive: a textured plane parallel to the image planes seen by a rectified rig
// (identity rotation, no distortion), the camera moving right and down. The right image is the
// left image of the same instant shifted by the disparity.
class SyncDiveTest : public ::testing::Test {
 protected:
  static constexpr int kWidth = 160, kHeight = 120, kFrames = 60, kDisparity = 12;
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("sync_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    texture_ = testing::RandomTexture(kWidth + 3 * 2 * kFrames + kDisparity + 20,
                                      kHeight + 2 * 2 * kFrames + 20, 3, 2.0);
    calibration_.image_width = kWidth;
    calibration_.image_height = kHeight;
    calibration_.K1 = calibration_.K2 = cv::Matx33d(150, 0, 80, 0, 150, 60, 0, 0, 1);
    calibration_.D1 = calibration_.D2 = {0, 0, 0, 0, 0};
    calibration_.T = cv::Vec3d(-0.1, 0, 0);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Image of dive instant k (left frame index k); -kFrames <= k < 2 * kFrames.
  cv::Mat View(int k, int shift_px) const {
    const int x = 3 * (k + kFrames) + shift_px, y = 2 * (k + kFrames);
    return texture_(cv::Rect(x, y, kWidth, kHeight)).clone();
  }
  // Left and right videos with right frame j = left frame j + offset.
  void WriteDive(int offset_frames, bool audio) {
    std::vector<cv::Mat> left, right;
    for (int i = 0; i < kFrames; ++i) {
      left.push_back(View(i, 0));
      right.push_back(View(i + offset_frames, kDisparity));
    }
    testing::TestVideoSpec spec;
    testing::TestVideoSpec right_spec;
    if (audio) {
      const size_t samples = size_t(kFrames / kFps * kRate);
      const size_t pad = kRate;
      const auto source = DiveSound(samples + 2 * pad, 9);
      const int64_t d = std::llround(offset_frames * kRate / kFps);
      spec.audio_rate = right_spec.audio_rate = kRate;
      spec.audio = CameraTrack(
          samples, [&](size_t n) { return source[pad + n]; }, 0.8f, 0.02f, 1);
      right_spec.audio = CameraTrack(
          samples, [&](size_t n) { return source[pad + n + d]; }, 0.4f, 0.02f, 2);
    }
    testing::WriteTestVideo(Left(), left, spec);
    testing::WriteTestVideo(Right(), right, right_spec);
  }
  std::string Left() const { return (dir_ / "left.mp4").string(); }
  std::string Right() const { return (dir_ / "right.mp4").string(); }
  static SyncOptions DiveOptions() {
    SyncOptions o;
    o.max_offset_frames = 10;
    o.window_s = 1.0;
    o.window_step_s = 100.0;
    o.visual.features.sift.downscale = 1.0;  // the frames are tiny already
    return o;
  }

  fs::path dir_;
  cv::Mat texture_;
  StereoCalibration calibration_;
};

TEST_F(SyncDiveTest, VisualSyncFindsKnownOffsetWithoutAudio) {
  constexpr int kOffset = 7;
  WriteDive(kOffset, /*audio=*/false);
  const SyncResult visual = EstimateVisualSync(Left(), Right(), calibration_, DiveOptions());
  EXPECT_EQ(visual.method, SyncMethod::kVisual);
  EXPECT_EQ(visual.offset_frames, kOffset);
  EXPECT_GT(visual.confidence, 0.5);
  RecordProperty("confidence", std::to_string(visual.confidence));
  const SyncResult dive = SynchroniseDive({Left()}, {Right()}, calibration_, DiveOptions());
  EXPECT_EQ(dive.method, SyncMethod::kVisual);
  EXPECT_EQ(dive.offset_frames, kOffset);
  EXPECT_NE(dive.note.find("no audio in"), std::string::npos) << dive.note;
  SyncOptions audio_only = DiveOptions();
  audio_only.method = SyncMethod::kAudio;
  EXPECT_THROW(SynchroniseDive({Left()}, {Right()}, calibration_, audio_only), InputError);
}

TEST_F(SyncDiveTest, VisualSyncFindsNegativeOffset) {
  WriteDive(-4, /*audio=*/false);
  const SyncResult visual = EstimateVisualSync(Left(), Right(), calibration_, DiveOptions());
  EXPECT_EQ(visual.offset_frames, -4);
  RecordProperty("confidence", std::to_string(visual.confidence));
}

TEST_F(SyncDiveTest, AutoUsesAudioFromTheFiles) {
  constexpr int kOffset = -6;
  WriteDive(kOffset, /*audio=*/true);
  const SyncResult dive = SynchroniseDive({Left()}, {Right()}, calibration_, DiveOptions());
  EXPECT_EQ(dive.method, SyncMethod::kAudio) << dive.note;
  EXPECT_EQ(dive.offset_frames, kOffset);
  RecordProperty("confidence", std::to_string(dive.confidence));
  SyncOptions fixed = DiveOptions();
  fixed.method = SyncMethod::kFixed;
  fixed.fixed_offset_frames = 3;
  const SyncResult f = SynchroniseDive({Left()}, {Right()}, calibration_, fixed);
  EXPECT_EQ(f.method, SyncMethod::kFixed);
  EXPECT_EQ(f.offset_frames, 3);
  EXPECT_EQ(OffsetAt(f, 1.0), 3);
}

}  // namespace
}  // namespace reefmesh
