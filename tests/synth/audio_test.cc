#include "synth/audio.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace reefmesh::synth {
namespace {

TEST(AudioTest, RightTrackIsTheLeftShiftedByTheOffset) {
  SynthAudioOptions o;
  o.ambient_noise = {0.0, 0.0};  // only the shared clicks
  o.gain = {1.0, 1.0};
  o.click_rate_hz = 5.0;
  const std::vector<Click> clicks = MakeClicks(o, 9, 4.0);
  ASSERT_GT(clicks.size(), 5u);
  const int64_t shift = 7 * 1600;  // 7 frames at 30 fps, 48 kHz
  std::vector<float> left(48000), right(48000 - shift);
  RenderAudio(o, clicks, 9, 0, 0, 0, left);
  RenderAudio(o, clicks, 9, 1, shift, 0, right);
  double energy = 0;
  for (size_t i = 0; i < right.size(); ++i) {
    ASSERT_FLOAT_EQ(right[i], left[i + shift]) << i;
    energy += right[i] * right[i];
  }
  EXPECT_GT(energy, 1.0);
}

TEST(AudioTest, ChunksAreIndependentOfHowTheTrackIsSplit) {
  SynthAudioOptions o;
  const std::vector<Click> clicks = MakeClicks(o, 4, 3.0);
  std::vector<float> whole(4800), a(1600), b(3200);
  RenderAudio(o, clicks, 4, 1, 0, 0, whole);
  RenderAudio(o, clicks, 4, 1, 0, 0, a);
  RenderAudio(o, clicks, 4, 1, 0, 1600, b);
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(whole[i], a[i]);
  for (size_t i = 0; i < b.size(); ++i) ASSERT_EQ(whole[1600 + i], b[i]);
}

TEST(AudioTest, CamerasHaveDifferentAmbientNoise) {
  SynthAudioOptions o;
  o.click_rate_hz = 0;
  std::vector<float> left(4800), right(4800);
  RenderAudio(o, {}, 4, 0, 0, 0, left);
  RenderAudio(o, {}, 4, 1, 0, 0, right);
  double l2 = 0, r2 = 0;
  for (size_t i = 0; i < left.size(); ++i) {
    l2 += left[i] * left[i];
    r2 += right[i] * right[i];
  }
  EXPECT_NEAR(std::sqrt(l2 / 4800), o.ambient_noise[0], 0.3 * o.ambient_noise[0]);
  EXPECT_NEAR(std::sqrt(r2 / 4800), o.ambient_noise[1], 0.3 * o.ambient_noise[1]);
}

}  // namespace
}  // namespace reefmesh::synth
