// Private to wta.cc: the AVX-512 forms of the two float winner-takes-all loops (the volumes of
// cbca, scanline and the other float aggregations), 16 lanes per instruction with mask registers.
// Same results as the AVX2 and scalar forms: NaN costs lose to every number, the first extreme
// value on ties, strict improvements only for the right view.
#pragma once

#include "stereo/core/simd.h"
#include "wta_avx512.h"  // FirstLanes, RightLanes, RightChunkPixels
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

// GCC 12 warns that the reductions' 512 -> 256-bit extracts read an unset pass-through operand
// (GCC bug 105593); the extracts themselves are well defined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace stereo::aggregation {
namespace {

// The 16-lane masks are the low halves of wta_avx512.h's 32-lane ones: whether lane i is valid
// does not depend on the block's width.
// Lanes [0, n) of a 16-lane block (n >= 0; all 16 for n >= 16).
inline __mmask16 FirstLanes16(int n) { return static_cast<__mmask16>(FirstLanes(n)); }

// Index of the first extreme number of curve[lo..hi] (hi >= lo; the minimum for costs, the
// maximum for similarities); `lo` when every value is NaN. As BestIndexFloat (wta.cc): the
// extreme value first, then the first index holding it (NaN equals nothing).
template <bool kSimilarity>
STEREO_TARGET_AVX512 inline int BestIndexFloatAvx512(const float* curve, int lo, int hi) {
  int first = lo;  // the first number
  while (first <= hi && curve[first] != curve[first]) ++first;
  if (first > hi) return lo;
  // Lane-wise min / max with the running value as second operand: a NaN lane keeps it (as the
  // scalar `v < best` does), and masked-off lanes keep it too.
  __m512 vbest = _mm512_set1_ps(curve[first]);
  const int n = hi - first + 1;
  const float* c = curve + first;
  int k = 0;
  for (; k + 16 <= n; k += 16) {
    const __m512 v = _mm512_loadu_ps(c + k);
    vbest = kSimilarity ? _mm512_max_ps(v, vbest) : _mm512_min_ps(v, vbest);
  }
  if (k < n) {
    const __mmask16 lanes = FirstLanes16(n - k);
    const __m512 v = _mm512_maskz_loadu_ps(lanes, c + k);
    vbest = kSimilarity ? _mm512_mask_max_ps(vbest, lanes, v, vbest) : _mm512_mask_min_ps(vbest, lanes, v, vbest);
  }
  // Every lane holds a number, so the reduction is a plain min / max.
  const float best = kSimilarity ? _mm512_reduce_max_ps(vbest) : _mm512_reduce_min_ps(vbest);
  const __m512 vb = _mm512_set1_ps(best);
  if (n <= 128) {
    // Up to eight blocks, all compared; the first hit without a data-dependent branch.
    uint64_t half[2] = {0, 0};
#pragma GCC unroll 8
    for (int b = 0; b < 8; ++b) {
      const __mmask16 lanes = FirstLanes16(std::clamp(n - 16 * b, 0, 16));
      const __mmask16 eq = _mm512_mask_cmp_ps_mask(lanes, vb, _mm512_maskz_loadu_ps(lanes, c + 16 * b), _CMP_EQ_OQ);
      half[b / 4] |= static_cast<uint64_t>(eq) << (16 * (b % 4));
    }
    const uint64_t first_low = _tzcnt_u64(half[0]);  // 64 when the extreme is not in the low half
    return first + static_cast<int>(first_low < 64 ? first_low : 64 + _tzcnt_u64(half[1]));
  }
  for (k = 0; k < n; k += 16) {
    const __mmask16 lanes = FirstLanes16(n - k);
    const __mmask16 eq = _mm512_mask_cmp_ps_mask(lanes, vb, _mm512_maskz_loadu_ps(lanes, c + k), _CMP_EQ_OQ);
    if (eq != 0) return first + k + __builtin_ctz(eq);
  }
  return first;  // not reached: best is one of the values
}

// Lanes i of a 16-lane block at candidate k0 with 0 <= k0 + i < nd.
inline __mmask16 RightLanes16(int k0, int nd) { return static_cast<__mmask16>(RightLanes(k0, nd)); }

// One pixel's candidates v of a chunk: a strict improvement takes the lane's k (kv).
template <bool kSimilarity>
STEREO_TARGET_AVX512 inline void RightStepFloat16(__m512 v, __m512i ones, __m512* vbest, __m512i* vidx, __m512i* kv) {
  const __mmask16 better = _mm512_cmp_ps_mask(v, *vbest, kSimilarity ? _CMP_GT_OQ : _CMP_LT_OQ);
  *vidx = _mm512_mask_mov_epi32(*vidx, better, *kv);
  *vbest = _mm512_mask_mov_ps(*vbest, better, v);
  *kv = _mm512_add_epi32(*kv, ones);
}

// The right view's indices of one float row, as RightRowBest (wta.cc) computes them, 16 output
// positions q per register (RightChunkPixels): x ascending visits each q's candidates k
// ascending, and only a strict (ordered, so never NaN) improvement takes the lane's k. Nothing
// is stored until a chunk is done (the per-pixel update re-loads what the previous pixel stored,
// one element off, which stalls store forwarding). Lanes outside [0, nd) are masked out of the
// load and hold the start value (infinity), which never strictly improves. kNoIndex = -1.
template <bool kSimilarity>
STEREO_TARGET_AVX512 inline void RightRowBestFloatChunked16(const float* row, int width, int nd, size_t stride,
                                                            std::vector<int32_t>* index) {
  const int span = width + nd - 1;
  const int chunks = (span + 15) / 16;
  index->resize(static_cast<size_t>(chunks) * 16);
  const __m512i lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i ones = _mm512_set1_epi32(1);
  const float start = kSimilarity ? -std::numeric_limits<float>::infinity() : std::numeric_limits<float>::infinity();
  const __m512 vstart = _mm512_set1_ps(start);
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const int q0 = 16 * chunk;
    const RightChunk c = RightChunkPixels(width, nd, q0, 16);
    __m512 vbest = vstart;
    __m512i vidx = _mm512_set1_epi32(-1);
    __m512i kv = _mm512_add_epi32(_mm512_set1_epi32(c.k0), lanes);
    // Pixel x reads k0 = c.k0 + (x - x_begin); the body (all lanes inside the curve) is
    // 0 <= k0 <= nd - 16, head and tail pay for the mask.
    const int body_begin = std::clamp(c.x_begin - c.k0, c.x_begin, c.x_end + 1);
    const int body_end = std::clamp(c.x_begin - c.k0 + nd - 16, body_begin - 1, c.x_end);  // inclusive
    int x = c.x_begin;
    for (; x < body_begin; ++x) {
      const int k0 = c.k0 + (x - c.x_begin);
      const float* src = row + static_cast<size_t>(x) * stride + k0;
      RightStepFloat16<kSimilarity>(_mm512_mask_loadu_ps(vstart, RightLanes16(k0, nd), src), ones, &vbest, &vidx, &kv);
    }
    for (; x <= body_end; ++x) {
      const int k0 = c.k0 + (x - c.x_begin);
      const float* src = row + static_cast<size_t>(x) * stride + k0;
      RightStepFloat16<kSimilarity>(_mm512_loadu_ps(src), ones, &vbest, &vidx, &kv);
    }
    for (; x <= c.x_end; ++x) {
      const int k0 = c.k0 + (x - c.x_begin);
      const float* src = row + static_cast<size_t>(x) * stride + k0;
      RightStepFloat16<kSimilarity>(_mm512_mask_loadu_ps(vstart, RightLanes16(k0, nd), src), ones, &vbest, &vidx, &kv);
    }
    _mm512_storeu_si512(index->data() + q0, vidx);
  }
}

}  // namespace
}  // namespace stereo::aggregation

#pragma GCC diagnostic pop
#endif  // STEREO_SIMD_X86
