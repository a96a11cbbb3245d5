// Private to stereo::refine: std::round (half away from zero) of 16 floats, the vector form of
// RoundHalfAway (refine_util.h) that the AVX-512 rows of lr_check, region voting, discontinuity
// and subpixel_enhance share. Include only inside #ifdef STEREO_SIMD_X86.
#pragma once

#include <immintrin.h>

#include "stereo/core/simd.h"

namespace stereo::refine::internal {

// The truncation plus one away from zero where the dropped part is >= 1/2 (v - trunc(v) is
// exact in float; the compare is ordered, so NaN keeps its truncation, NaN).
STEREO_TARGET_AVX512 inline __m512 RoundHalfAwayAvx512(__m512 v) {
  const __m512 sign = _mm512_set1_ps(-0.0f);
  const __m512 t = _mm512_roundscale_ps(v, _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC);
  const __mmask16 away = _mm512_cmp_ps_mask(_mm512_andnot_ps(sign, _mm512_sub_ps(v, t)), _mm512_set1_ps(0.5f), _CMP_GE_OQ);
  return _mm512_mask_add_ps(t, away, t, _mm512_or_ps(_mm512_set1_ps(1.0f), _mm512_and_ps(sign, v)));
}

}  // namespace stereo::refine::internal
