// Private to bt_cost.cc: one row of the Birchfield-Tomasi cost. The scalar form (BtRowScalar)
// is the reference; bt_row_avx2.cc holds the AVX2 form, chosen at run time (ActiveSimd()), whose
// lanes compute exactly the scalar expression and whose tail is BtCells itself.
#pragma once

#include <algorithm>
#include <cstddef>

#include "stereo/support/cost_common.h"

namespace stereo::costs::bt_internal {

constexpr int kMaxChannels = 3;  // CheckPair admits 1 or 3

// Row y of both images. left[p] is left plane p's row (planes 0..C-1 intensity, C..2C-1 lower,
// 2C..3C-1 upper bound of the half-sample range); rrev holds the right planes' rows reversed
// (support::ReversedRows: plane p at rrev[p * width], index W-1-x_r).
struct BtRowInput {
  int width = 0, channels = 0, min_disparity = 0, num_disparities = 0;
  float worst = 0.0f;          // the cost outside the right image
  float trunc = 0.0f;          // costs are min(mean, trunc)
  const float* left[3 * kMaxChannels] = {};
  const float* rrev = nullptr;
};

// Left pixel x's costs of disparity indices [k, ke); r points at the reversed right rows'
// index of disparity index 0 for this pixel. The left values are read once, before the loop
// (the stores to out may alias them as far as the compiler knows).
inline void BtCells(const BtRowInput& in, int x, const float* r, int k, int ke, float* out) {
  const int channels = in.channels;
  const size_t width = static_cast<size_t>(in.width);
  const float channel_count = static_cast<float>(channels), trunc = in.trunc;
  float l[kMaxChannels], l_lo[kMaxChannels], l_hi[kMaxChannels];
  for (int c = 0; c < channels; ++c) {
    l[c] = in.left[c][x];
    l_lo[c] = in.left[channels + c][x];
    l_hi[c] = in.left[2 * channels + c][x];
  }
  for (; k < ke; ++k) {
    float sum = 0.0f;
    for (int c = 0; c < channels; ++c) {
      const float rv = r[c * width + k];
      const float r_lo = r[(channels + c) * width + k], r_hi = r[(2 * channels + c) * width + k];
      const float d_lr = std::max(0.0f, std::max(l[c] - r_hi, r_lo - l[c]));
      const float d_rl = std::max(0.0f, std::max(rv - l_hi[c], l_lo[c] - rv));
      sum += std::min(d_lr, d_rl);
    }
    out[k] = std::min(sum / channel_count, trunc);
  }
}

// Left pixel x: sets the cells outside the right image to `worst`, returns the reversed right
// rows' pointer of disparity index 0 and the computable range [*kb, *ke).
inline const float* PrepareBtPixel(const BtRowInput& in, int x, float* out, int* kb, int* ke) {
  return support::BeginCostCurve(in.rrev, x, in.width, in.min_disparity, in.num_disparities, in.worst, out, kb, ke);
}

// The row's W x D costs into out_row (pixel-major, D per pixel), one disparity at a time.
inline void BtRowScalar(const BtRowInput& in, float* out_row) {
  for (int x = 0; x < in.width; ++x) {
    float* out = out_row + static_cast<size_t>(x) * in.num_disparities;
    int kb, ke;
    const float* r = PrepareBtPixel(in, x, out, &kb, &ke);
    BtCells(in, x, r, kb, ke, out);
  }
}

// The AVX2 form (same bits); false when the build has no x86 SIMD paths (then the caller runs
// BtRowScalar). Call only when ActiveSimd() >= avx2.
bool BtRowAvx2(const BtRowInput& in, float* out_row);

}  // namespace stereo::costs::bt_internal
