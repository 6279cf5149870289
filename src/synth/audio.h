#pragma once
// The dive's sound: clicks at random instants (Poisson) heard by both cameras, each camera with
// its own gain and its own ambient noise. Sample n of a camera's track is at dive time
// (n + first_dive_sample) / sample_rate on the left video's clock, so the right track is the
// left one shifted by whole samples (the sync signal).

#include <cstdint>
#include <span>
#include <vector>

#include "synth/synth_options.h"

namespace reefmesh::synth {

struct Click {
  int64_t dive_sample = 0;  // onset, in samples of the left clock
  double amplitude = 0;
  double frequency_hz = 0;  // ring of the click
  uint64_t seed = 0;        // its noise burst, the same in both tracks
};

std::vector<Click> MakeClicks(const SynthAudioOptions& options, uint64_t seed, double duration_s);

// Fills `out` with samples [first_sample, first_sample + out.size()) of the track of `camera`
// (0 left, 1 right) whose sample 0 is dive sample `first_dive_sample`. Values in about [-1, 1].
void RenderAudio(const SynthAudioOptions& options, std::span<const Click> clicks, uint64_t seed,
                 int camera, int64_t first_dive_sample, int64_t first_sample, std::span<float> out);

}  // namespace reefmesh::synth
