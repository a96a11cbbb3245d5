// Private to wta.cc: the AVX-512BW forms of the two uint16 winner-takes-all loops, 32 lanes per
// instruction with mask registers instead of the AVX2 forms' compare-and-blend. Measured on Zen 4
// (KITTI 1242x375, D = 128, one thread, the fused kernel's WTA rows of a frame): left view 8.5 ->
// 6.4, right view 9.0 -> 5.7 million TSC cycles.
// Same results as the AVX2 and scalar forms: the first minimum on ties, strict improvements only.
#pragma once

#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <vector>

// GCC 12 warns that the 512 -> 256-bit extract reads an unset pass-through operand (GCC bug
// 105593); the extract itself is well defined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace stereo::aggregation {
namespace {

// Lanes [0, n) of a 32-lane uint16 block, n in [0, 32].
inline __mmask32 FirstLanes(int n) { return n >= 32 ? ~__mmask32{0} : (__mmask32{1} << n) - 1; }

// Index of the first minimum of curve[lo..hi] (hi >= lo).
STEREO_TARGET_AVX512 inline int BestIndexU16Avx512(const uint16_t* curve, int lo, int hi) {
  const __m512i vff = _mm512_set1_epi16(-1);
  __m512i vmin = vff;
  const int n = hi - lo + 1;
  const uint16_t* c = curve + lo;
  int k = 0;
  for (; k + 32 <= n; k += 32) vmin = _mm512_min_epu16(vmin, _mm512_loadu_si512(c + k));
  if (k < n) vmin = _mm512_min_epu16(vmin, _mm512_mask_loadu_epi16(vff, FirstLanes(n - k), c + k));
  const __m256i m256 = _mm256_min_epu16(_mm512_castsi512_si256(vmin), _mm512_extracti64x4_epi64(vmin, 1));
  const __m128i m128 = _mm_min_epu16(_mm256_castsi256_si128(m256), _mm256_extracti128_si256(m256, 1));
  const __m512i vb = _mm512_set1_epi16(static_cast<short>(_mm_extract_epi16(_mm_minpos_epu16(m128), 0)));
  for (k = 0; k < n; k += 32) {
    const __mmask32 lanes = FirstLanes(n - k);
    const __mmask32 eq = _mm512_mask_cmpeq_epu16_mask(lanes, vb, _mm512_maskz_loadu_epi16(lanes, c + k));
    if (eq != 0) return lo + k + __builtin_ctz(eq);
  }
  return lo;  // not reached: the minimum is one of the values
}

// The right view by output chunk (RightRowBestChunked16 in wta.cc and the form below): output
// positions q in [q0, q0 + lanes) take candidates k = q - (W-1-x) in [0, nd) from the pixels
// x in [x_begin, x_end]; k0 is the first pixel's k in lane 0.
struct RightChunk {
  int x_begin, x_end, k0;
};
inline RightChunk RightChunkPixels(int width, int nd, int q0, int lanes) {
  RightChunk c;
  c.x_begin = std::max(0, width - 1 - q0 - (lanes - 1));
  c.x_end = std::min(width - 1, width - 1 - q0 + nd - 1);
  c.k0 = q0 - (width - 1 - c.x_begin);
  return c;
}

// The right view's indices of one row, as RightRowBestChunked16 (wta.cc) computes them, 32
// output positions q per register. Candidate lanes with k outside [0, nd) are masked out of the
// load and count as the maximum, which never strictly improves.
STEREO_TARGET_AVX512 inline void RightRowBestChunked32(const uint16_t* row, int width, int nd, size_t stride,
                                                       std::vector<uint16_t>* index) {
  const int span = width + nd - 1;
  const int chunks = (span + 31) / 32;
  index->resize(static_cast<size_t>(chunks) * 32);
  const __m512i lanes = _mm512_set_epi16(31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17, 16, 15, 14,
                                         13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  const __m512i ones = _mm512_set1_epi16(1);
  const __m512i vff = _mm512_set1_epi16(-1);
  const __m512i vnd = _mm512_set1_epi16(static_cast<short>(nd));
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const int q0 = 32 * chunk;
    const RightChunk c = RightChunkPixels(width, nd, q0, 32);
    __m512i vmin = vff, vidx = vff;  // vidx: kNoIndex
    int k0 = c.k0;
    __m512i kv = _mm512_add_epi16(_mm512_set1_epi16(static_cast<short>(k0)), lanes);
    for (int x = c.x_begin; x <= c.x_end; ++x, ++k0, kv = _mm512_add_epi16(kv, ones)) {
      const uint16_t* src = row + static_cast<size_t>(x) * stride + k0;
      __m512i v;
      if (k0 >= 0 && k0 + 32 <= nd) {
        v = _mm512_loadu_si512(src);
      } else {
        // k in [0, nd) as signed 16-bit lanes (nd < 32000, |k| below 32768).
        const __mmask32 valid = _mm512_cmpge_epi16_mask(kv, _mm512_setzero_si512()) & _mm512_cmplt_epi16_mask(kv, vnd);
        v = _mm512_mask_loadu_epi16(vff, valid, src);
      }
      const __mmask32 better = _mm512_cmplt_epu16_mask(v, vmin);
      vidx = _mm512_mask_mov_epi16(vidx, better, kv);
      vmin = _mm512_min_epu16(v, vmin);
    }
    _mm512_storeu_si512(index->data() + q0, vidx);
  }
}

}  // namespace
}  // namespace stereo::aggregation

#pragma GCC diagnostic pop
#endif  // STEREO_SIMD_X86
