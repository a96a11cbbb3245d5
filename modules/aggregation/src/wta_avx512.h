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
  if (n <= 128) {
    // Up to four blocks: all compared, the first hit found without a data-dependent branch (where
    // the minimum lies is what an early exit would have to predict).
    __mmask32 eq[4];
#pragma GCC unroll 4
    for (int b = 0; b < 4; ++b) {
      const __mmask32 lanes = FirstLanes(std::clamp(n - 32 * b, 0, 32));
      eq[b] = _mm512_mask_cmpeq_epu16_mask(lanes, vb, _mm512_maskz_loadu_epi16(lanes, c + 32 * b));
    }
    const uint64_t low = _cvtmask64_u64(_mm512_kunpackd(eq[1], eq[0]));
    const uint64_t high = _cvtmask64_u64(_mm512_kunpackd(eq[3], eq[2]));
    const uint64_t first_low = _tzcnt_u64(low);  // 64 when the minimum is not in the low half
    return lo + static_cast<int>(first_low < 64 ? first_low : 64 + _tzcnt_u64(high));
  }
  for (k = 0; k < n; k += 32) {
    const __mmask32 lanes = FirstLanes(n - k);
    const __mmask32 eq = _mm512_mask_cmpeq_epu16_mask(lanes, vb, _mm512_maskz_loadu_epi16(lanes, c + k));
    if (eq != 0) return lo + k + __builtin_ctz(eq);
  }
  return lo;  // not reached: the minimum is one of the values
}

// Index of the first minimum of the 32 * kBlocks (1..8) values at c, without a branch: the form
// above picks the half holding the first hit with a branch, which mispredicts wherever the
// winners move between the halves, and is a call per pixel.
template <int kBlocks>
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline int BestIndexBlocksU16Avx512(const uint16_t* c) {
  static_assert(kBlocks >= 1 && kBlocks <= 8, "up to 256 values");
  __m512i v[kBlocks];
#pragma GCC unroll 8
  for (int b = 0; b < kBlocks; ++b) v[b] = _mm512_loadu_si512(c + 32 * b);
  __m512i m = v[0];
#pragma GCC unroll 8
  for (int b = 1; b < kBlocks; ++b) m = _mm512_min_epu16(m, v[b]);
  const __m256i m256 = _mm256_min_epu16(_mm512_castsi512_si256(m), _mm512_extracti64x4_epi64(m, 1));
  const __m128i m128 = _mm_min_epu16(_mm256_castsi256_si128(m256), _mm256_extracti128_si256(m256, 1));
  const __m512i vb = _mm512_broadcastw_epi16(_mm_minpos_epu16(m128));
  __mmask32 eq[8] = {0, 0, 0, 0, 0, 0, 0, 0};
#pragma GCC unroll 8
  for (int b = 0; b < kBlocks; ++b) eq[b] = _mm512_cmpeq_epu16_mask(vb, v[b]);
  // The first set bit of the words w[0..], from the last word back (conditional moves).
  constexpr int kWords = (kBlocks + 1) / 2;
  int first = 0;
#pragma GCC unroll 4
  for (int w = kWords - 1; w >= 0; --w) {
    const uint64_t bits = _cvtmask64_u64(_mm512_kunpackd(eq[2 * w + 1], eq[2 * w]));
    first = bits != 0 ? 64 * w + static_cast<int>(_tzcnt_u64(bits)) : first;
  }
  return first;
}

// The left view's winners of one row as WtaRow finds them (the first minimum over the disparities
// [lo, hi] whose match lies inside the right image): index[x] = k, or 0xFFFF where there is none.
// One loop with the search inlined, so that the out-of-order core overlaps neighbouring pixels.
STEREO_TARGET_AVX512 inline void LeftRowBestU16Avx512(const uint16_t* row, int width, int nd, size_t stride, int dmin,
                                                      uint16_t* index) {
  for (int x = 0; x < width; ++x) {
    const int lo = std::max(0, x - width + 1 - dmin), hi = std::min(nd - 1, x - dmin);
    const uint16_t* curve = row + static_cast<size_t>(x) * stride;
    int k;
    switch (hi - lo + 1) {
      case 32: k = lo + BestIndexBlocksU16Avx512<1>(curve + lo); break;
      case 64: k = lo + BestIndexBlocksU16Avx512<2>(curve + lo); break;
      case 96: k = lo + BestIndexBlocksU16Avx512<3>(curve + lo); break;
      case 128: k = lo + BestIndexBlocksU16Avx512<4>(curve + lo); break;
      case 256: k = lo + BestIndexBlocksU16Avx512<8>(curve + lo); break;
      default: k = lo > hi ? 0xFFFF : BestIndexU16Avx512(curve, lo, hi); break;
    }
    index[x] = static_cast<uint16_t>(k);
  }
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

// Lanes i of a 32-lane block at candidate k0 with 0 <= k0 + i < nd (nd < 32000, |k0| < 32768).
inline __mmask32 RightLanes(int k0, int nd) {
  uint32_t valid = k0 < 0 ? (k0 <= -32 ? 0u : ~0u << -k0) : ~0u;
  if (nd - k0 < 32) valid &= nd - k0 <= 0 ? 0u : (~0u >> (32 - (nd - k0)));
  return valid;
}

// One pixel's candidates v of a chunk: a strict improvement takes the lane's k (kv).
STEREO_TARGET_AVX512 inline void RightStep32(__m512i v, __m512i ones, __m512i* vmin, __m512i* vidx, __m512i* kv) {
  const __mmask32 better = _mm512_cmplt_epu16_mask(v, *vmin);
  *vidx = _mm512_mask_mov_epi16(*vidx, better, *kv);
  *vmin = _mm512_min_epu16(v, *vmin);
  *kv = _mm512_add_epi16(*kv, ones);
}

// The right view's indices of one row, as RightRowBestChunked16 (wta.cc) computes them, 32
// output positions q per register. Candidate lanes with k outside [0, nd) are masked out of the
// load and count as the maximum, which never strictly improves. Each chunk's pixels split into
// a head (lanes below k = 0), a body (all 32 lanes inside the curve) and a tail (lanes at k >= nd)
// so that only head and tail pay for the mask and the body's loop has no branch (a mask for
// every pixel and a branch between both kinds before; KITTI D = 128, 1 thread, loaded machine:
// the fused kernel ~1 ms faster).
STEREO_TARGET_AVX512 inline void RightRowBestChunked32(const uint16_t* row, int width, int nd, size_t stride,
                                                       std::vector<uint16_t>* index) {
  const int span = width + nd - 1;
  const int chunks = (span + 31) / 32;
  index->resize(static_cast<size_t>(chunks) * 32);
  const __m512i lanes = _mm512_set_epi16(31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17, 16, 15, 14,
                                         13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  const __m512i ones = _mm512_set1_epi16(1);
  const __m512i vff = _mm512_set1_epi16(-1);
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const int q0 = 32 * chunk;
    const RightChunk c = RightChunkPixels(width, nd, q0, 32);
    __m512i vmin = vff, vidx = vff;  // vidx: kNoIndex
    __m512i kv = _mm512_add_epi16(_mm512_set1_epi16(static_cast<short>(c.k0)), lanes);
    // Pixel x reads k0 = c.k0 + (x - x_begin); the body is 0 <= k0 <= nd - 32.
    const int body_begin = std::clamp(c.x_begin - c.k0, c.x_begin, c.x_end + 1);
    const int body_end = std::clamp(c.x_begin - c.k0 + nd - 32, body_begin - 1, c.x_end);  // inclusive
    int x = c.x_begin;
    for (; x < body_begin; ++x) {
      const int k0 = c.k0 + (x - c.x_begin);
      RightStep32(_mm512_mask_loadu_epi16(vff, RightLanes(k0, nd), row + static_cast<size_t>(x) * stride + k0),
                  ones, &vmin, &vidx, &kv);
    }
    for (; x <= body_end; ++x) {
      const int k0 = c.k0 + (x - c.x_begin);
      RightStep32(_mm512_loadu_si512(row + static_cast<size_t>(x) * stride + k0), ones, &vmin, &vidx, &kv);
    }
    for (; x <= c.x_end; ++x) {
      const int k0 = c.k0 + (x - c.x_begin);
      RightStep32(_mm512_mask_loadu_epi16(vff, RightLanes(k0, nd), row + static_cast<size_t>(x) * stride + k0),
                  ones, &vmin, &vidx, &kv);
    }
    _mm512_storeu_si512(index->data() + q0, vidx);
  }
}

}  // namespace
}  // namespace stereo::aggregation

#pragma GCC diagnostic pop
#endif  // STEREO_SIMD_X86
