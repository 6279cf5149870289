#include "synth/audio.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "synth/noise.h"

namespace reefmesh::synth {
namespace {

enum Stream : uint64_t { kClicks = 51, kAmbient = 52 };
// A click lasts this many decay times (then it is below 1e-4 of its peak).
constexpr double kClickLengthDecays = 10.0;
// Taps of the moving average that makes the ambient noise low-pass ("rumble").
constexpr int kAmbientTaps = 6;

}  // namespace

std::vector<Click> MakeClicks(const SynthAudioOptions& o, uint64_t seed, double duration_s) {
  std::vector<Click> clicks;
  if (o.click_rate_hz <= 0) return clicks;
  Rng rng(Hash(seed, kClicks));
  double t = 0;
  while (true) {
    t += -std::log(1.0 - rng.Uniform()) / o.click_rate_hz;  // exponential gaps: Poisson
    if (t >= duration_s) break;
    Click c;
    c.dive_sample = static_cast<int64_t>(std::llround(t * o.sample_rate_hz));
    c.amplitude = o.click_amplitude * rng.Uniform(0.5, 1.0);
    c.frequency_hz = rng.Uniform(1500.0, 5000.0);
    c.seed = rng.Next();
    clicks.push_back(c);
  }
  return clicks;
}

void RenderAudio(const SynthAudioOptions& o, std::span<const Click> clicks, uint64_t seed,
                 int camera, int64_t first_dive_sample, int64_t first_sample,
                 std::span<float> out) {
  const double sr = o.sample_rate_hz;
  const int64_t click_len = static_cast<int64_t>(kClickLengthDecays * o.click_decay_s * sr);
  const uint64_t ambient_key = Hash(seed, kAmbient, camera);
  const double gain = o.gain[camera], noise = o.ambient_noise[camera];
  const int64_t n0 = first_dive_sample + first_sample;  // dive sample of out[0]
  const int64_t n1 = n0 + static_cast<int64_t>(out.size());
  for (size_t i = 0; i < out.size(); ++i) {
    const int64_t own = first_sample + static_cast<int64_t>(i);  // the camera's own sample index
    double ambient = 0;
    for (int k = 0; k < kAmbientTaps; ++k) ambient += HashGauss(ambient_key, own - k);
    out[i] = static_cast<float>(noise * ambient / std::sqrt(static_cast<double>(kAmbientTaps)));
  }
  auto first = std::lower_bound(clicks.begin(), clicks.end(), n0 - click_len,
                                [](const Click& c, int64_t n) { return c.dive_sample < n; });
  for (auto it = first; it != clicks.end() && it->dive_sample < n1; ++it) {
    const int64_t begin = std::max(n0, it->dive_sample),
                  end = std::min(n1, it->dive_sample + click_len);
    for (int64_t n = begin; n < end; ++n) {
      const int64_t k = n - it->dive_sample;
      const double tk = k / sr;
      const double wave = 0.6 * std::sin(2 * std::numbers::pi * it->frequency_hz * tk) +
                          0.4 * HashGauss(it->seed, k);
      out[n - n0] +=
          static_cast<float>(gain * it->amplitude * std::exp(-tk / o.click_decay_s) * wave);
    }
  }
}

}  // namespace reefmesh::synth
