#pragma once
// Counter-based randomness: every random value is a hash of (seed, integer coordinates), so
// results do not depend on evaluation order or on how the work is split across threads.

#include <cmath>
#include <cstdint>
#include <numbers>

namespace reefmesh::synth {

// splitmix64 finaliser: a bijective 64-bit mix with good avalanche.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

inline uint64_t Hash(uint64_t seed, int64_t a, int64_t b = 0, int64_t c = 0) {
  uint64_t h = Mix64(seed ^ 0x5bd1e9955bd1e995ULL);
  h = Mix64(h ^ static_cast<uint64_t>(a));
  h = Mix64(h ^ static_cast<uint64_t>(b));
  return Mix64(h ^ static_cast<uint64_t>(c));
}

// Uniform in [0, 1) from the top 53 bits.
inline double ToUnit(uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

inline double HashUnit(uint64_t seed, int64_t a, int64_t b = 0, int64_t c = 0) {
  return ToUnit(Hash(seed, a, b, c));
}

// Approximately standard normal, cheaply: the sum of four 16-bit uniforms (Irwin-Hall), scaled
// to unit variance. Tails end at +-3.46, fine for sensor noise.
inline double HashGaussFast(uint64_t seed, int64_t a, int64_t b = 0, int64_t c = 0) {
  const uint64_t h = Hash(seed, a, b, c);
  const double sum =
      static_cast<double>((h & 0xffff) + ((h >> 16) & 0xffff) + ((h >> 32) & 0xffff) + (h >> 48));
  return (sum * (1.0 / 65536.0) - 2.0) * 1.7320508075688772;
}

// Standard normal (Box-Muller on two hashes).
inline double HashGauss(uint64_t seed, int64_t a, int64_t b = 0, int64_t c = 0) {
  const uint64_t h = Hash(seed, a, b, c);
  const double u1 = (static_cast<double>(h >> 40) + 0.5) * 0x1.0p-24;
  const double u2 = static_cast<double>(h & 0xffffff) * 0x1.0p-24;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

// A small sequential generator seeded from a hash, for serial set-up code.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(Mix64(seed)) {}
  double Uniform() { return ToUnit(Next()); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  double Gauss() {
    const double u1 = 1.0 - Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * Uniform());
  }
  // Poisson by inversion (small means) or a rounded normal (large means).
  int64_t Poisson(double mean) {
    if (mean > 50) return std::max<int64_t>(0, std::llround(mean + std::sqrt(mean) * Gauss()));
    const double limit = std::exp(-mean);
    int64_t k = 0;
    for (double p = Uniform(); p > limit; p *= Uniform()) ++k;
    return k;
  }
  uint64_t Next() { return Mix64(state_ += 0x9e3779b97f4a7c15ULL); }

 private:
  uint64_t state_;
};

// 2D gradient noise (Perlin style, quintic fade), about [-1, 1], zero on lattice points. Not
// periodic: the lattice gradients are hashes of the integer coordinates.
inline double GradientNoise(uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  const double tx = x - fx, ty = y - fy;
  // Gradients from 16 directions, picked by the hash (no trigonometry per call).
  static constexpr double kGx[16] = {1,        0.92388,  0.70711, 0.38268,  0,        -0.38268,
                                     -0.70711, -0.92388, -1,      -0.92388, -0.70711, -0.38268,
                                     0,        0.38268,  0.70711, 0.92388};
  auto corner = [&](int64_t cx, int64_t cy, double dx, double dy) {
    const int k = static_cast<int>(Hash(seed, cx, cy) & 15);
    return kGx[k] * dx + kGx[(k + 12) & 15] * dy;
  };
  const double n00 = corner(ix, iy, tx, ty);
  const double n10 = corner(ix + 1, iy, tx - 1, ty);
  const double n01 = corner(ix, iy + 1, tx, ty - 1);
  const double n11 = corner(ix + 1, iy + 1, tx - 1, ty - 1);
  auto fade = [](double t) { return t * t * t * (t * (t * 6 - 15) + 10); };
  const double u = fade(tx), v = fade(ty);
  const double a = n00 + u * (n10 - n00);
  const double b = n01 + u * (n11 - n01);
  return 1.4142135623730951 * (a + v * (b - a));
}

// Fractal sum of `octaves` gradient-noise layers, each rotated and shifted (no grid-aligned
// artefacts), normalised to about [-1, 1]. Wavelength of the first octave is 1.
inline double Fbm(uint64_t seed, double x, double y, int octaves, double gain = 0.5) {
  double sum = 0, norm = 0, amp = 1, freq = 1;
  for (int o = 0; o < octaves; ++o) {
    const double angle = 0.7 + 1.3 * o;
    const double c = std::cos(angle), s = std::sin(angle);
    const double u = (c * x - s * y) * freq + 17.3 * o;
    const double v = (s * x + c * y) * freq - 9.1 * o;
    sum += amp * GradientNoise(seed + 1013 * o, u, v);
    norm += amp;
    amp *= gain;
    freq *= 2.0;
  }
  return sum / norm;
}

}  // namespace reefmesh::synth
