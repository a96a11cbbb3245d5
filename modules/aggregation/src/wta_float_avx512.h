// Private to wta.cc: the AVX-512 forms of the float winner-takes-all loops (the volumes of cbca,
// scanline and the other float aggregations): one pixel's winner, and both views of a row from
// one read of it; 16 lanes per instruction with mask registers.
// Same results as the AVX2 and scalar forms: NaN costs lose to every number, the first extreme
// value on ties, strict improvements only for the right view.
#pragma once

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#include "wta_avx512.h"  // RightLanes, RightChunkPixels
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation {
namespace {

// The 16-lane masks are the low halves of wta_avx512.h's 32-lane ones: whether lane i is valid
// does not depend on the block's width.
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
    const __mmask16 lanes = simd::FirstLanes16(n - k);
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
      const __mmask16 lanes = simd::FirstLanes16(std::clamp(n - 16 * b, 0, 16));
      const __mmask16 eq = _mm512_mask_cmp_ps_mask(lanes, vb, _mm512_maskz_loadu_ps(lanes, c + 16 * b), _CMP_EQ_OQ);
      half[b / 4] |= static_cast<uint64_t>(eq) << (16 * (b % 4));
    }
    const uint64_t first_low = _tzcnt_u64(half[0]);  // 64 when the extreme is not in the low half
    return first + static_cast<int>(first_low < 64 ? first_low : 64 + _tzcnt_u64(half[1]));
  }
  for (k = 0; k < n; k += 16) {
    const __mmask16 lanes = simd::FirstLanes16(n - k);
    const __mmask16 eq = _mm512_mask_cmp_ps_mask(lanes, vb, _mm512_maskz_loadu_ps(lanes, c + k), _CMP_EQ_OQ);
    if (eq != 0) return first + k + __builtin_ctz(eq);
  }
  return first;  // not reached: best is one of the values
}

// Lanes i of a 16-lane block at candidate k0 with 0 <= k0 + i < nd.
inline __mmask16 RightLanes16(int k0, int nd) { return static_cast<__mmask16>(RightLanes(k0, nd)); }

// One pixel's candidates v of a chunk: a strict improvement takes the lane's k (kv). The
// running extreme is min / max(v, best), which keeps best for a NaN v and equals best on ties,
// as the strict test does: the chain from pixel to pixel is that one instruction (a masked move
// behind the compare took both latencies).
template <bool kSimilarity>
STEREO_TARGET_AVX512 inline void RightStepFloat16(__m512 v, __m512i kv, __m512* vbest, __m512i* vidx) {
  const __mmask16 better = _mm512_cmp_ps_mask(v, *vbest, kSimilarity ? _CMP_GT_OQ : _CMP_LT_OQ);
  *vidx = _mm512_mask_mov_epi32(*vidx, better, kv);
  *vbest = kSimilarity ? _mm512_max_ps(v, *vbest) : _mm512_min_ps(v, *vbest);
}

// Both views of one float row from one read of it: the row is walked in blocks of 16 pixels;
// each block's left winners come first (BestIndexFloatAvx512, written to left[x]; -1 where x
// has no candidate), then the block's pixels step every right-view chunk they feed while the
// block is still in L1 (chunk states kept between blocks, a chunk's index stored once its last
// pixel is done). Each chunk sees its pixels in ascending x, as RightRowBest (wta.cc) scans
// them, so the same indices: only a strict (ordered, so never NaN)
// improvement takes the lane's k, and lanes outside [0, nd) are masked out of the load and hold
// the start value (infinity), which never strictly improves; kNoIndex = -1. A separate right
// pass re-read the row (W x D floats, often more than L2 holds) in an order the prefetchers do
// not follow: the right view cost about twice the left one.
template <bool kSimilarity>
STEREO_TARGET_AVX512 inline void BothViewsFloatAvx512(const float* row, int width, int nd, size_t stride, int dmin,
                                                      int32_t* left, std::vector<int32_t>* index) {
  const int span = width + nd - 1;
  const int chunks = (span + 15) / 16;
  index->resize(static_cast<size_t>(chunks) * 16);
  thread_local std::vector<float> best_state;  // 16 lanes per chunk
  thread_local std::vector<int32_t> index_state;
  best_state.resize(static_cast<size_t>(chunks) * 16);
  index_state.resize(best_state.size());
  const float start = kSimilarity ? -std::numeric_limits<float>::infinity() : std::numeric_limits<float>::infinity();
  const __m512 vstart = _mm512_set1_ps(start);
  const __m512i none = _mm512_set1_epi32(-1);
  const __m512i lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  for (int c = 0; c < chunks; ++c) {
    _mm512_storeu_ps(&best_state[16 * c], vstart);
    _mm512_storeu_si512(&index_state[16 * c], none);
  }
  // The curve of pixel x + kAhead is prefetched line by line while pixel x is searched: the
  // row is read in order, yet the loads of each new curve waited on memory (measured on KITTI,
  // D = 128, one thread: 16.7 -> 15.2 ms a frame with 6 to 10 pixels ahead, none gained at 32).
  constexpr int kAhead = 8;
  for (int xb = 0; xb < width; xb += 16) {
    const int xe = std::min(xb + 16, width) - 1;  // inclusive
    for (int x = xb; x <= xe; ++x) {
      if (x + kAhead < width) {
        const char* ahead = reinterpret_cast<const char*>(row + static_cast<size_t>(x + kAhead) * stride);
        for (int b = 0; b < nd * 4; b += 64) _mm_prefetch(ahead + b, _MM_HINT_T0);
      }
      const int lo = std::max(0, x - width + 1 - dmin), hi = std::min(nd - 1, x - dmin);
      left[x] = lo > hi ? -1 : BestIndexFloatAvx512<kSimilarity>(row + static_cast<size_t>(x) * stride, lo, hi);
    }
    // Chunk c (q0 = 16 c) takes pixels x with W-1-x in [q0 - (nd - 1), q0 + 15].
    const int c_first = std::max(0, (width - 16 - xe + 15) / 16);
    const int c_last = std::min(chunks - 1, (width - 2 - xb + nd) / 16);
    for (int c = c_first; c <= c_last; ++c) {
      const int q0 = 16 * c;
      const RightChunk rc = RightChunkPixels(width, nd, q0, 16);
      const int x_begin = std::max(xb, rc.x_begin), x_end = std::min(xe, rc.x_end);
      __m512 vbest = _mm512_loadu_ps(&best_state[16 * c]);
      __m512i vidx = _mm512_loadu_si512(&index_state[16 * c]);
      for (int x = x_begin; x <= x_end; ++x) {
        const int k0 = q0 - (width - 1 - x);
        const float* src = row + static_cast<size_t>(x) * stride + k0;
        const __m512 v = k0 >= 0 && k0 <= nd - 16 ? _mm512_loadu_ps(src)
                                                  : _mm512_mask_loadu_ps(vstart, RightLanes16(k0, nd), src);
        RightStepFloat16<kSimilarity>(v, _mm512_add_epi32(_mm512_set1_epi32(k0), lanes), &vbest, &vidx);
      }
      if (rc.x_end <= xe) {
        _mm512_storeu_si512(index->data() + q0, vidx);
      } else {
        _mm512_storeu_ps(&best_state[16 * c], vbest);
        _mm512_storeu_si512(&index_state[16 * c], vidx);
      }
    }
  }
}

}  // namespace
}  // namespace stereo::aggregation

STEREO_IGNORE_GCC105593_END
#endif  // STEREO_SIMD_X86
