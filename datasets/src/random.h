// Small deterministic random numbers for the synthetic generator.
//
// std::uniform_*_distribution and std::normal_distribution give different sequences on
// different standard libraries, so the generator uses its own: splitmix64 for streams and a
// stateless hash for textures (a texture value depends only on its coordinates, so both views
// sample the very same surface pattern wherever they look).
#pragma once

#include <cstdint>

namespace stereo::datasets {

// splitmix64 finaliser: a good 64-bit mixing function.
inline uint64_t Mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// Uniform double in [0, 1) from the top 53 bits.
inline double ToUnit(uint64_t bits) { return static_cast<double>(bits >> 11) * (1.0 / 9007199254740992.0); }

// Hash of a few integer coordinates (negative values are fine: they wrap as unsigned).
inline uint64_t HashCoords(uint64_t salt, int64_t a, int64_t b, int64_t c) {
  uint64_t h = Mix64(salt + 0x9e3779b97f4a7c15ull);
  h = Mix64(h ^ static_cast<uint64_t>(a));
  h = Mix64(h ^ (static_cast<uint64_t>(b) * 0x9e3779b97f4a7c15ull));
  return Mix64(h ^ (static_cast<uint64_t>(c) * 0xc2b2ae3d27d4eb4full));
}

class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    state_ += 0x9e3779b97f4a7c15ull;
    return Mix64(state_);
  }
  double Uniform() { return ToUnit(Next()); }                       // [0, 1)
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  int UniformInt(int lo, int hi) {                                  // [lo, hi], hi >= lo
    const uint64_t span = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo + 1);
    return lo + static_cast<int>(Next() % span);
  }
  // Standard normal approximated by the Irwin-Hall sum of 12 uniforms (mean 0, variance 1,
  // tails cut at +-6): pure arithmetic, so identical on every platform, unlike log/cos.
  double Normal() {
    double sum = 0.0;
    for (int i = 0; i < 12; ++i) sum += Uniform();
    return sum - 6.0;
  }

 private:
  uint64_t state_;
};

}  // namespace stereo::datasets
