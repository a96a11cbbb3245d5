// Private to the sgm stage: the problem description shared by the two sweep implementations.
#pragma once

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <vector>

#include "stereo/aggregation/sgm.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/progress.h"

namespace stereo::aggregation::sgm_internal {

constexpr int kMaxPenalty = 30000;  // integer units; keeps every bound in sgm.h below 2^24
constexpr int kPad = 8;             // guard elements before and after each pixel's path costs

struct Direction {
  int di, dj;  // p - r = (i - di, j - dj) in sweep coordinates; di == 0 only for the horizontal
};

// Everything a sweep needs; built once by AggregateSgm (or the fused kernel, which has no input
// volume: in == nullptr).
struct Problem {
  const CostVolume* in = nullptr;
  int width = 0, height = 0, nd = 0;
  int ndp = 0;     // nd rounded up to a multiple of 16
  int stride = 0;  // ndp + 2 * kPad
  float scale = 1.0f;
  uint32_t cmax = 0;
  uint32_t p1 = 0, p2 = 0;
  bool adaptive = false;
  std::array<uint32_t, 256> p2_table{};
  std::vector<uint8_t> gray;  // rounded gray image, only for adaptive P2
  std::vector<Direction> dirs;
  // Rows swept so far, for Context::progress (2 x height in all); may be null.
  ProgressCounter* progress = nullptr;
};

// Called by every sweep before row i > 0 and after its last row: counts the finished row without
// holding a row lock (the progress callback may write to a terminal).
inline void RowSwept(const Problem& p) {
  if (p.progress != nullptr) p.progress->Add(1);
}

// Forward half of the directions for 4, 8 or 16 paths (the backward sweep mirrors the image):
// the first num_paths / 2 entries of kForwardDirectionOrder.
inline constexpr Direction kForwardDirectionOrder[8] = {{0, 1}, {1, 0}, {1, 1},  {1, -1},
                                                        {1, 2}, {1, -2}, {2, 1}, {2, -1}};
std::vector<Direction> ForwardDirections(int num_paths);

// Cmax of sgm.h: the volume's declared cost bound, else its largest computable cost.
uint32_t MaxCost(const CostVolume& in, float scale);

// Input element -> integer cost (sgm.h: min(value, Cmax); floats scaled and clamped).
template <typename T>
inline T ConvertCost(uint8_t v, const Problem& p) { return static_cast<T>(std::min<uint32_t>(v, p.cmax)); }
template <typename T>
inline T ConvertCost(uint16_t v, const Problem& p) { return static_cast<T>(std::min<uint32_t>(v, p.cmax)); }
template <typename T>
inline T ConvertCost(float v, const Problem& p) {
  if (!(v < FLT_MAX)) return static_cast<T>(p.cmax);
  const float s = std::nearbyint(std::max(v, 0.0f) * p.scale);
  return s >= static_cast<float>(p.cmax) ? static_cast<T>(p.cmax) : static_cast<T>(s);
}

// Generic sweeps: any path type (uint16 / uint32) and sum type, scalar code. Writes `out`
// (kU16 or kF32, already shaped).
void RunScalarSweeps(const Problem& p, bool path16, CostVolume* out);

// The AVX2 fused sweeps for 16-bit path costs; returns false (and does nothing) when they do not
// apply (no AVX2 build, more than 1024 disparities). `out` as above.
bool RunFusedSweeps16(const Problem& p, CostVolume* out);

// The AVX2 fused sweeps for 8-bit path costs (uint8 input, uint16 output, Cmax + P2 <= 255);
// returns false (and does nothing) when they do not apply.
bool RunFusedSweeps8(const Problem& p, CostVolume* out);

// Validates `options` and fills every field of *p but `in` and `cmax` for a width x height x nd
// problem; `unit` = float_scale for float volumes, else 1 (sgm.h). Throws InvalidArgument as
// AggregateSgm documents (penalties above kMaxPenalty, adaptive_p2 without a left image of the
// right size).
void BuildProblem(const SgmOptions& options, int width, int height, int nd, float unit,
                  const Image& left, Problem* p);

// Which sweeps AggregateSgmWith runs. kAuto picks the fastest that applies; the others force a
// slower implementation (tests compare every one with the reference).
enum class SweepChoice { kAuto, kNoPath8, kScalar };

// AggregateSgm with an explicit sweep choice; returns which sweeps ran ("path8", "path16" or
// "scalar").
const char* AggregateSgmWith(const Context& context, const CostVolume& in, const Image& left,
                             const SgmOptions& options, SweepChoice choice, CostVolume* out);

}  // namespace stereo::aggregation::sgm_internal
