// Private to region_voting.cc: the winning bin of a vote histogram, the bin with the most votes
// (ties: the lower bin), by a scan of every bin. A scalar form and an AVX-512 form (16 bins per
// instruction: the maximum first, then its first index) with the same result; a region's
// histogram over a range of 128 disparities is then scanned in ~20 instructions.
#pragma once

#include <cstdint>

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

namespace stereo::refine::internal {

// Index of the first largest of votes[0, n) (n >= 1).
inline int FirstMaxBinScalar(const int* votes, int n) {
  int winner = 0;
  for (int b = 1; b < n; ++b) winner = votes[b] > votes[winner] ? b : winner;
  return winner;
}

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_BEGIN

STEREO_TARGET_AVX512 inline int FirstMaxBinAvx512(const int* votes, int n) {
  // Masked-off lanes hold INT32_MIN, below every count (counts are >= 0).
  const __m512i floor = _mm512_set1_epi32(INT32_MIN);
  __m512i best = floor;
  for (int b = 0; b < n; b += 16) {
    best = _mm512_max_epi32(best, _mm512_mask_loadu_epi32(floor, simd::FirstLanes16(n - b), votes + b));
  }
  const __m512i top = _mm512_set1_epi32(_mm512_reduce_max_epi32(best));
  for (int b = 0;; b += 16) {
    const __mmask16 hit = _mm512_mask_cmpeq_epi32_mask(simd::FirstLanes16(n - b), top, _mm512_maskz_loadu_epi32(simd::FirstLanes16(n - b), votes + b));
    if (hit != 0) return b + __builtin_ctz(hit);
  }
}

STEREO_IGNORE_GCC105593_END
#endif

}  // namespace stereo::refine::internal
