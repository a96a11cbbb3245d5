// Private to scanline.cc: one step of the scanline recursion over a pixel's D path costs,
//   l[k] = (cp[k] + min(lq[k], lq[k -+ 1] + P1, minq + P2)) - minq,
// with P1, P2 = the `off` values where the right image's edge flag er[k] is 0, else the `on`
// ones. lq and l are padded with +inf at [-1] and [nd]. Returns min_k l[k].
#pragma once

#include <cstdint>

namespace stereo::aggregation::scanline_internal {

struct StepPenalties {
  float p1_off, p1_on, p2_off, p2_on;
};

// The AVX-512 form, 16 disparities per instruction; the same float operations in the same order
// per disparity as the scalar recursion, so the same bits (min is exact). Null when the build
// has no x86 SIMD paths; call only when ActiveSimd() is avx512 (stereo/core/simd.h).
using StepFn = float (*)(const float* cp, const float* lq, float minq, const uint8_t* er, int nd,
                         const StepPenalties& p, float* l);
StepFn StepAvx512();

}  // namespace stereo::aggregation::scanline_internal
