// The AVX-512 scanline step (scanline_step.h). A partial last block uses masked loads and
// stores: its lanes past nd are neither stored nor part of the minimum.
#include "scanline_step.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <limits>

// GCC 12 warns that masked intrinsics read an unset pass-through operand (GCC bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace stereo::aggregation::scanline_internal {
namespace {

STEREO_TARGET_AVX512 float Step(const float* cp, const float* lq, float minq, const uint8_t* er,
                                int nd, const StepPenalties& p, float* l) {
  const __m512 p1a = _mm512_set1_ps(p.p1_off), p1b = _mm512_set1_ps(p.p1_on);
  const __m512 p2a = _mm512_set1_ps(p.p2_off), p2b = _mm512_set1_ps(p.p2_on);
  const __m512 mq = _mm512_set1_ps(minq);
  const __m512 inf = _mm512_set1_ps(std::numeric_limits<float>::infinity());
  __m512 lmin = inf;
  int k = 0;
  // Whole blocks with plain loads and stores (masked ones cost more on some cores).
  for (; k + 16 <= nd; k += 16) {
    const __m128i flags = _mm_loadu_si128(reinterpret_cast<const __m128i*>(er + k));
    const __mmask16 edge = _mm_test_epi8_mask(flags, flags);
    const __m512 p1 = _mm512_mask_blend_ps(edge, p1a, p1b), p2 = _mm512_mask_blend_ps(edge, p2a, p2b);
    __m512 best = _mm512_loadu_ps(lq + k);
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_loadu_ps(lq + k - 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_loadu_ps(lq + k + 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(mq, p2));
    const __m512 v = _mm512_sub_ps(_mm512_add_ps(_mm512_loadu_ps(cp + k), best), mq);
    _mm512_storeu_ps(l + k, v);
    lmin = _mm512_min_ps(lmin, v);
  }
  if (k < nd) {
    const __mmask16 m = static_cast<__mmask16>((1u << (nd - k)) - 1);
    const __m128i flags = _mm_maskz_loadu_epi8(m, er + k);
    const __mmask16 edge = _mm_test_epi8_mask(flags, flags);
    const __m512 p1 = _mm512_mask_blend_ps(edge, p1a, p1b), p2 = _mm512_mask_blend_ps(edge, p2a, p2b);
    __m512 best = _mm512_maskz_loadu_ps(m, lq + k);
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_maskz_loadu_ps(m, lq + k - 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_maskz_loadu_ps(m, lq + k + 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(mq, p2));
    const __m512 v = _mm512_sub_ps(_mm512_add_ps(_mm512_maskz_loadu_ps(m, cp + k), best), mq);
    _mm512_mask_storeu_ps(l + k, m, v);
    lmin = _mm512_mask_min_ps(lmin, m, lmin, v);
  }
  return _mm512_reduce_min_ps(lmin);
}

}  // namespace

StepFn StepAvx512() { return Step; }

}  // namespace stereo::aggregation::scanline_internal

#pragma GCC diagnostic pop

#else

namespace stereo::aggregation::scanline_internal {
StepFn StepAvx512() { return nullptr; }
}  // namespace stereo::aggregation::scanline_internal

#endif
