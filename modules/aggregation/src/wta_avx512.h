// Private to wta.cc and wta_row_parts.cc: the AVX-512BW forms of the two uint16 winner-takes-all loops, 32 lanes per
// instruction with mask registers instead of the AVX2 forms' compare-and-blend. Measured on Zen 4
// (KITTI 1242x375, D = 128, one thread, the fused kernel's WTA rows of a frame): left view 8.5 ->
// 6.4, right view 9.0 -> 5.7 million TSC cycles.
// Same results as the AVX2 and scalar forms: the first minimum on ties, strict improvements only.
#pragma once

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation {
namespace {

// Index of the first minimum of curve[lo..hi] (hi >= lo).
STEREO_TARGET_AVX512 inline int BestIndexU16Avx512(const uint16_t* curve, int lo, int hi) {
  const __m512i vff = _mm512_set1_epi16(-1);
  __m512i vmin = vff;
  const int n = hi - lo + 1;
  const uint16_t* c = curve + lo;
  int k = 0;
  for (; k + 32 <= n; k += 32) vmin = _mm512_min_epu16(vmin, _mm512_loadu_si512(c + k));
  if (k < n) vmin = _mm512_min_epu16(vmin, _mm512_mask_loadu_epi16(vff, simd::FirstLanes32(n - k), c + k));
  const __m256i m256 = _mm256_min_epu16(_mm512_castsi512_si256(vmin), _mm512_extracti64x4_epi64(vmin, 1));
  const __m128i m128 = _mm_min_epu16(_mm256_castsi256_si128(m256), _mm256_extracti128_si256(m256, 1));
  const __m512i vb = _mm512_set1_epi16(static_cast<short>(_mm_extract_epi16(_mm_minpos_epu16(m128), 0)));
  if (n <= 128) {
    // Up to four blocks: all compared, the first hit found without a data-dependent branch (where
    // the minimum lies is what an early exit would have to predict).
    __mmask32 eq[4];
#pragma GCC unroll 4
    for (int b = 0; b < 4; ++b) {
      const __mmask32 lanes = simd::FirstLanes32(std::clamp(n - 32 * b, 0, 32));
      eq[b] = _mm512_mask_cmpeq_epu16_mask(lanes, vb, _mm512_maskz_loadu_epi16(lanes, c + 32 * b));
    }
    const uint64_t low = _cvtmask64_u64(_mm512_kunpackd(eq[1], eq[0]));
    const uint64_t high = _cvtmask64_u64(_mm512_kunpackd(eq[3], eq[2]));
    const uint64_t first_low = _tzcnt_u64(low);  // 64 when the minimum is not in the low half
    return lo + static_cast<int>(first_low < 64 ? first_low : 64 + _tzcnt_u64(high));
  }
  for (k = 0; k < n; k += 32) {
    const __mmask32 lanes = simd::FirstLanes32(n - k);
    const __mmask32 eq = _mm512_mask_cmpeq_epu16_mask(lanes, vb, _mm512_maskz_loadu_epi16(lanes, c + k));
    if (eq != 0) return lo + k + __builtin_ctz(eq);
  }
  return lo;  // not reached: the minimum is one of the values
}

// Index of the first minimum of the 32 * kBlocks (1..16) values at c, without a branch: the form
// above picks the half holding the first hit with a branch, which mispredicts wherever the
// winners move between the halves, and is a call per pixel. kMasked: of the first n values only
// (32 (kBlocks - 1) < n <= 32 kBlocks; the others read as 0xFFFF, which never precede the first
// minimum: a tie at 0xFFFF finds lane 0 first).
template <int kBlocks, bool kMasked = false>
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline int BestIndexBlocksU16Avx512(const uint16_t* c,
                                                                                        int n = 32 * kBlocks) {
  static_assert(kBlocks >= 1 && kBlocks <= 16, "up to 512 values");
  __m512i v[kBlocks];
#pragma GCC unroll 16
  for (int b = 0; b < kBlocks; ++b) {
    if (kMasked && b == kBlocks - 1) {
      v[b] = _mm512_mask_loadu_epi16(_mm512_set1_epi16(-1), simd::FirstLanes32(n - 32 * b), c + 32 * b);
    } else {
      v[b] = _mm512_loadu_si512(c + 32 * b);
    }
  }
  __m512i m = v[0];
#pragma GCC unroll 16
  for (int b = 1; b < kBlocks; ++b) m = _mm512_min_epu16(m, v[b]);
  const __m256i m256 = _mm256_min_epu16(_mm512_castsi512_si256(m), _mm512_extracti64x4_epi64(m, 1));
  const __m128i m128 = _mm_min_epu16(_mm256_castsi256_si128(m256), _mm256_extracti128_si256(m256, 1));
  const __m512i vb = _mm512_broadcastw_epi16(_mm_minpos_epu16(m128));
  __mmask32 eq[16] = {};
#pragma GCC unroll 16
  for (int b = 0; b < kBlocks; ++b) eq[b] = _mm512_cmpeq_epu16_mask(vb, v[b]);
  // The first set bit of the words w[0..], from the last word back (conditional moves).
  constexpr int kWords = (kBlocks + 1) / 2;
  int first = 0;
#pragma GCC unroll 8
  for (int w = kWords - 1; w >= 0; --w) {
    const uint64_t bits = _cvtmask64_u64(_mm512_kunpackd(eq[2 * w + 1], eq[2 * w]));
    first = bits != 0 ? 64 * w + static_cast<int>(_tzcnt_u64(bits)) : first;
  }
  return first;
}

// The left view's winners of one row as WtaRow finds them (the first minimum over the disparities
// [lo, hi] whose match lies inside the right image): index[x] = k, or 0xFFFF where there is none.
// One loop with the search inlined, so that the out-of-order core overlaps neighbouring pixels.
// With kBlocks = nd / 32 rounded up (nd <= 512): every pixel through the branchless search, whole
// ranges (n == 32 kBlocks) without masks, others (borders, a partial last block) with their last
// block masked. At 2964x2000, D = 512, a sixth of the pixels lie within D of the left border (n <
// D), and the whole ranges (n = 512) had no case below: both took BestIndexU16Avx512's loops and
// its data-dependent branch.
// Pixels [x_begin, x_end) of the row, pixel x's costs at row + (x - row_x0) * stride (row_x0 = 0:
// a whole row; else a part of one that holds only those pixels).
template <int kBlocks>
STEREO_TARGET_AVX512 void LeftRowBestBlocksU16Avx512(const uint16_t* row, int width, int nd, size_t stride, int dmin,
                                                     uint16_t* index, int x_begin, int x_end, int row_x0) {
  for (int x = x_begin; x < x_end; ++x) {
    const int lo = std::max(0, x - width + 1 - dmin), hi = std::min(nd - 1, x - dmin);
    const uint16_t* curve = row + static_cast<size_t>(x - row_x0) * stride + lo;
    const int n = hi - lo + 1;
    int k;
    if (n == 32 * kBlocks) {
      k = lo + BestIndexBlocksU16Avx512<kBlocks>(curve);
    } else if (n <= 0) {
      k = 0xFFFF;
    } else {
      // n < 32 kBlocks: the blocks it needs, the last one masked.
      switch ((n + 31) / 32) {
#define STEREO_WTA_MASKED_CASE(b) \
  case b: k = lo + BestIndexBlocksU16Avx512<(b <= kBlocks ? b : 1), true>(curve, n); break;
        STEREO_WTA_MASKED_CASE(1) STEREO_WTA_MASKED_CASE(2) STEREO_WTA_MASKED_CASE(3) STEREO_WTA_MASKED_CASE(4)
        STEREO_WTA_MASKED_CASE(5) STEREO_WTA_MASKED_CASE(6) STEREO_WTA_MASKED_CASE(7) STEREO_WTA_MASKED_CASE(8)
        STEREO_WTA_MASKED_CASE(9) STEREO_WTA_MASKED_CASE(10) STEREO_WTA_MASKED_CASE(11) STEREO_WTA_MASKED_CASE(12)
        STEREO_WTA_MASKED_CASE(13) STEREO_WTA_MASKED_CASE(14) STEREO_WTA_MASKED_CASE(15)
#undef STEREO_WTA_MASKED_CASE
        default: k = lo + BestIndexBlocksU16Avx512<kBlocks, true>(curve, n); break;
      }
    }
    index[x] = static_cast<uint16_t>(k);
  }
}

// The winners of pixels [x_begin, x_end) (default: the whole row) into index[x]; pixel x's costs
// at row + (x - row_x0) * stride.
STEREO_TARGET_AVX512 inline void LeftRowBestU16Avx512(const uint16_t* row, int width, int nd, size_t stride, int dmin,
                                                      uint16_t* index, int x_begin = 0, int x_end = -1,
                                                      int row_x0 = 0) {
  if (x_end < 0) x_end = width;
  switch ((nd + 31) / 32) {
    case 4: LeftRowBestBlocksU16Avx512<4>(row, width, nd, stride, dmin, index, x_begin, x_end, row_x0); return;
    case 8: LeftRowBestBlocksU16Avx512<8>(row, width, nd, stride, dmin, index, x_begin, x_end, row_x0); return;
    case 16: LeftRowBestBlocksU16Avx512<16>(row, width, nd, stride, dmin, index, x_begin, x_end, row_x0); return;
    default: break;
  }
  for (int x = x_begin; x < x_end; ++x) {
    const int lo = std::max(0, x - width + 1 - dmin), hi = std::min(nd - 1, x - dmin);
    const uint16_t* curve = row + static_cast<size_t>(x - row_x0) * stride;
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

// The sub-pixel disparities of 16 pixels (lanes [0, n) stored) as WtaRow's scalar loop writes them
// without uniqueness: dmin + k + the fit's offset, in double, rounded to float once; lanes outside
// `valid` get DisparityMap::kInvalid (NaN). kd = dmin + k; cm / c0 / cp the costs at k - 1, k,
// k + 1 in the lanes `fits` (k strictly inside the pixel's range; elsewhere offset 0, as the scalar
// loop's k == lo or k == hi). Integer costs make the fit's sums exact in int32 (as in the scalar
// doubles), leaving one division and one addition in double: the scalar result bit for bit.
// (KITTI D = 128: the scalar offsets and their division were ~40 % of the WTA rows' time.)
STEREO_TARGET_AVX512 inline void SubpixelBlock16(__m512i kd, __m512i cm, __m512i c0, __m512i cp, __mmask16 fits,
                                                 __mmask16 valid, bool parabola, int n, float* out) {
  const __m512i den = parabola ? _mm512_add_epi32(_mm512_sub_epi32(cm, _mm512_add_epi32(c0, c0)), cp)
                               : _mm512_max_epi32(_mm512_sub_epi32(cm, c0), _mm512_sub_epi32(cp, c0));
  const __mmask16 fit = fits & _mm512_cmpgt_epi32_mask(den, _mm512_setzero_si512());
  const __m512i num = _mm512_sub_epi32(cm, cp), twice = _mm512_add_epi32(den, den);
  __m256 half[2];
#pragma GCC unroll 2
  for (int h = 0; h < 2; ++h) {
    const __m256i n32 = h == 0 ? _mm512_castsi512_si256(num) : _mm512_extracti64x4_epi64(num, 1);
    const __m256i d32 = h == 0 ? _mm512_castsi512_si256(twice) : _mm512_extracti64x4_epi64(twice, 1);
    const __m256i k32 = h == 0 ? _mm512_castsi512_si256(kd) : _mm512_extracti64x4_epi64(kd, 1);
    const __mmask8 m = static_cast<__mmask8>(fit >> (8 * h));
    // maskz: +0.0 where there is no fit, the scalar loop's `offset = 0.0`.
    const __m512d offset = _mm512_maskz_div_pd(m, _mm512_cvtepi32_pd(n32), _mm512_cvtepi32_pd(d32));
    half[h] = _mm512_cvtpd_ps(_mm512_add_pd(_mm512_cvtepi32_pd(k32), offset));
  }
  const __m512 both = _mm512_insertf32x8(_mm512_castps256_ps512(half[0]), half[1], 1);
  const __m512 result = _mm512_mask_mov_ps(_mm512_set1_ps(std::numeric_limits<float>::quiet_NaN()), valid, both);
  _mm512_mask_storeu_ps(out, simd::FirstLanes16(n), result);
}

// Whether the vector fits below may index a row: every element offset of the row (and one past
// it) in int32, as their gathers take them.
inline bool SubpixelRowFits(int width, int nd, size_t stride) {
  return static_cast<int64_t>(width) * static_cast<int64_t>(stride) + nd < (int64_t{1} << 30);
}

// 16 costs at element offsets `at` of row (lanes `m`, others 0): the low half of a 32-bit gather,
// or (`high`) its high half, the cost at at + 1. Reads the two costs at `at` and `at + 1` only.
STEREO_TARGET_AVX512 inline __m512i GatherCosts(const uint16_t* row, __m512i at, __mmask16 m, bool high) {
  const __m512i pairs = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m, at, row, 2);
  return high ? _mm512_srli_epi32(pairs, 16) : _mm512_and_si512(pairs, _mm512_set1_epi32(0xFFFF));
}

// The 16 pixels x = x0 + lane of a row with their candidate range [lo, hi], the lanes inside the
// row (stored), those with a candidate (valid) and their winners k (valid lanes only).
struct WinnerLanes16 {
  __mmask16 stored, valid;
  __m512i x, lo, hi, k;
};

// The left view from LeftRowBestU16Avx512's winners: lo = max(0, x - width + 1 - dmin),
// hi = min(nd - 1, x - dmin), the candidates with x - d inside.
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline WinnerLanes16 LeftWinners16(int x0, int width, int nd,
                                                                                    int dmin, const uint16_t* winners) {
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  WinnerLanes16 w;
  w.stored = simd::FirstLanes16(std::min(16, width - x0));
  w.x = _mm512_add_epi32(_mm512_set1_epi32(x0), lane);
  w.lo = _mm512_max_epi32(_mm512_setzero_si512(), _mm512_add_epi32(w.x, _mm512_set1_epi32(1 - width - dmin)));
  w.hi = _mm512_min_epi32(_mm512_set1_epi32(nd - 1), _mm512_sub_epi32(w.x, _mm512_set1_epi32(dmin)));
  w.valid = w.stored & _mm512_cmple_epi32_mask(w.lo, w.hi);
  w.k = _mm512_cvtepu16_epi32(_mm256_maskz_loadu_epi16(w.valid, winners + x0));
  return w;
}

// The right view (x is xr) from its chunked winners index[q] (0xFFFF: no strict improvement, the
// range's first; `index_size` entries): lo = max(0, -xr - dmin), hi = min(nd - 1, width - 1 - xr -
// dmin), the candidates with xr + d inside; lane i reads index[q0 - i], q0 = width - 1 - dmin - x0.
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline WinnerLanes16 RightWinners16(int x0, int width, int nd,
                                                                                     int dmin, const uint16_t* index,
                                                                                     int index_size) {
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i reverse = _mm512_setr_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  WinnerLanes16 w;
  w.stored = simd::FirstLanes16(std::min(16, width - x0));
  w.x = _mm512_add_epi32(_mm512_set1_epi32(x0), lane);
  w.lo = _mm512_max_epi32(_mm512_setzero_si512(), _mm512_sub_epi32(_mm512_set1_epi32(-dmin), w.x));
  w.hi = _mm512_min_epi32(_mm512_set1_epi32(nd - 1), _mm512_sub_epi32(_mm512_set1_epi32(width - 1 - dmin), w.x));
  w.valid = w.stored & _mm512_cmple_epi32_mask(w.lo, w.hi);
  // The 16 entries from q0 - 15, reversed (those inside the array).
  const int first = width - 1 - dmin - x0 - 15;
  const int in_lo = std::clamp(-first, 0, 16), in_hi = std::clamp(index_size - first, 0, 16);
  const __mmask16 inside = static_cast<__mmask16>(simd::FirstLanes16(in_hi) & ~simd::FirstLanes16(in_lo));
  const __m512i entries = _mm512_cvtepu16_epi32(_mm256_maskz_loadu_epi16(inside, index + first));
  const __m512i at_q = _mm512_permutexvar_epi32(reverse, entries);
  w.k = _mm512_mask_blend_epi32(_mm512_cmpeq_epi32_mask(at_q, _mm512_set1_epi32(0xFFFF)), at_q, w.lo);
  return w;
}

// The left view's disparities of one row from LeftRowBestU16Avx512's winners, with a sub-pixel fit
// and no uniqueness (WtaRow's scalar loop otherwise). SubpixelRowFits must hold.
STEREO_TARGET_AVX512 inline void LeftRowSubpixelU16Avx512(const uint16_t* row, int width, int nd, size_t stride,
                                                          int dmin, bool parabola, const uint16_t* winners,
                                                          float* out) {
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i lane_at = _mm512_mullo_epi32(lane, _mm512_set1_epi32(static_cast<int>(stride)));
  const __m512i zero = _mm512_setzero_si512(), one = _mm512_set1_epi32(1);
  for (int x0 = 0; x0 < width; x0 += 16) {
    const int n = std::min(16, width - x0);
    const WinnerLanes16 w = LeftWinners16(x0, width, nd, dmin, winners);
    const __m512i k = w.k;
    const __mmask16 valid = w.valid;
    const __mmask16 fits = valid & _mm512_cmpgt_epi32_mask(k, w.lo) & _mm512_cmplt_epi32_mask(k, w.hi);
    // Costs k - 1 and k as one pair, k + 1 as the high half of the pair at k (k < hi: inside).
    const __m512i at = _mm512_add_epi32(_mm512_add_epi32(_mm512_set1_epi32(x0 * static_cast<int>(stride)), lane_at), k);
    const __m512i at_m = _mm512_sub_epi32(at, one);
    const __m512i pair_m = _mm512_mask_i32gather_epi32(zero, fits, at_m, row, 2);
    const __m512i cm = _mm512_and_si512(pair_m, _mm512_set1_epi32(0xFFFF)), c0 = _mm512_srli_epi32(pair_m, 16);
    const __m512i cp = GatherCosts(row, at, fits, true);
    SubpixelBlock16(_mm512_add_epi32(k, _mm512_set1_epi32(dmin)), cm, c0, cp, fits, valid, parabola, n, out + x0);
  }
}

// The right view's disparities of one row from its chunked winners index[q] (0xFFFF: no strict
// improvement, the range's first; `index_size` entries), as LeftRowSubpixelU16Avx512: candidate k
// of right pixel xr is left pixel xr + dmin + k's value k, at (xr + dmin + k) * stride + k.
STEREO_TARGET_AVX512 inline void RightRowSubpixelU16Avx512(const uint16_t* row, int width, int nd, size_t stride,
                                                           int dmin, bool parabola, const uint16_t* index,
                                                           int index_size, float* out) {
  const int s = static_cast<int>(stride);
  const __m512i vs = _mm512_set1_epi32(s), step = _mm512_set1_epi32(s + 1);
  for (int x0 = 0; x0 < width; x0 += 16) {
    const int n = std::min(16, width - x0);
    const WinnerLanes16 w = RightWinners16(x0, width, nd, dmin, index, index_size);
    const __m512i xr = w.x, k = w.k;
    const __mmask16 valid = w.valid;
    const __mmask16 fits = valid & _mm512_cmpgt_epi32_mask(k, w.lo) & _mm512_cmplt_epi32_mask(k, w.hi);
    // Cost t at (xr + dmin) * stride + t * (stride + 1): k - 1 and k as low halves (the next
    // element is inside, before candidate k + 1), k + 1 as the high half of the element before it.
    const __m512i at = _mm512_add_epi32(_mm512_mullo_epi32(_mm512_add_epi32(xr, _mm512_set1_epi32(dmin)), vs),
                                        _mm512_mullo_epi32(k, step));
    const __m512i cm = GatherCosts(row, _mm512_sub_epi32(at, step), fits, false);
    const __m512i c0 = GatherCosts(row, at, fits, false);
    const __m512i cp = GatherCosts(row, _mm512_add_epi32(at, vs), fits, true);
    SubpixelBlock16(_mm512_add_epi32(k, _mm512_set1_epi32(dmin)), cm, c0, cp, fits, valid, parabola, n, out + x0);
  }
}

// Without uniqueness or sub-pixel fit the winners are the disparities: 16 pixels per step instead
// of WtaRow's scalar loops (~2.5 % of the fused kernel's CPU at 2964x2000, D = 512). dmin + k in
// int32 converts to float exactly, as the scalar static_cast does; NaN where no candidate is inside.
STEREO_TARGET_AVX512 inline __m512 PlainDisparities16(__m512i k, int dmin, __mmask16 valid) {
  const __m512 d = _mm512_cvtepi32_ps(_mm512_add_epi32(k, _mm512_set1_epi32(dmin)));
  return _mm512_mask_mov_ps(_mm512_set1_ps(std::numeric_limits<float>::quiet_NaN()), valid, d);
}

// The left view from LeftRowBestU16Avx512's winners, as WtaRow's plain loop writes it.
STEREO_TARGET_AVX512 inline void LeftRowPlainU16Avx512(int width, int nd, int dmin, const uint16_t* winners,
                                                       float* out) {
  for (int x0 = 0; x0 < width; x0 += 16) {
    const WinnerLanes16 w = LeftWinners16(x0, width, nd, dmin, winners);
    _mm512_mask_storeu_ps(out + x0, w.stored, PlainDisparities16(w.k, dmin, w.valid));
  }
}

// The right view from its chunked winners index[q] (0xFFFF: the range's first), as WtaRow's plain
// loop writes it; the index read as RightRowSubpixelU16Avx512 reads it.
STEREO_TARGET_AVX512 inline void RightRowPlainU16Avx512(int width, int nd, int dmin, const uint16_t* index,
                                                        int index_size, float* out) {
  for (int x0 = 0; x0 < width; x0 += 16) {
    const WinnerLanes16 w = RightWinners16(x0, width, nd, dmin, index, index_size);
    _mm512_mask_storeu_ps(out + x0, w.stored, PlainDisparities16(w.k, dmin, w.valid));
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

// The right view's indices of one chunk of 32 output positions q0 = 32 chunk .. q0 + 31, as
// RightRowBestChunked16 (wta.cc) computes them. Candidate lanes with k outside [0, nd) are masked
// out of the load and count as the maximum, which never strictly improves. The chunk's pixels
// split into a head (lanes below k = 0), a body (all 32 lanes inside the curve) and a tail (lanes
// at k >= nd) so that only head and tail pay for the mask and the body's loop has no branch (a
// mask for every pixel and a branch between both kinds before; KITTI D = 128, 1 thread, loaded
// machine: the fused kernel ~1 ms faster).
struct RightRowConstants {
  __m512i lanes, ones, vff, vnd;
};
STEREO_TARGET_AVX512 inline RightRowConstants MakeRightRowConstants(int nd) {
  return {_mm512_set_epi16(31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17, 16, 15, 14, 13, 12, 11, 10, 9,
                           8, 7, 6, 5, 4, 3, 2, 1, 0),
          _mm512_set1_epi16(1), _mm512_set1_epi16(-1), _mm512_set1_epi16(static_cast<short>(nd))};
}

// Steps x = x_from .. x_to (inclusive, ascending, inside the chunk's pixels c) of chunk `q0`'s
// running winners (vmin, vidx); pixel x's costs at row + (x - row_x0) * stride.
// Inlined, and on locals: through the pointers (__m512i may alias the row) each step would store
// and reload both (the row-at-once loop 2.7x slower when it was a call).
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline void RightChunkSteps32(
    const uint16_t* row, int row_x0, int nd, size_t stride, const RightChunk& c, int x_from, int x_to,
    const RightRowConstants& v, __m512i* vmin_io, __m512i* vidx_io) {
  __m512i vmin = *vmin_io, vidx = *vidx_io;
  const ptrdiff_t sstride = static_cast<ptrdiff_t>(stride);
  __m512i kv = _mm512_add_epi16(_mm512_set1_epi16(static_cast<short>(c.k0 + (x_from - c.x_begin))), v.lanes);
  // Pixel x reads k0 = c.k0 + (x - x_begin); the body is 0 <= k0 <= nd - 32.
  const int body_begin = std::clamp(c.x_begin - c.k0, x_from, x_to + 1);
  const int body_end = std::clamp(c.x_begin - c.k0 + nd - 32, body_begin - 1, x_to);  // inclusive
  // Head and tail: the lanes inside the curve are those with kv < nd as unsigned (k < 0 wraps
  // to >= 0x8000), one compare on the register that holds each lane's k (RightLanes' scalar
  // bounds per pixel were most of these steps' cost).
  int x = x_from;
  for (; x < body_begin; ++x) {
    const int k0 = c.k0 + (x - c.x_begin);
    RightStep32(_mm512_mask_loadu_epi16(v.vff, _mm512_cmplt_epu16_mask(kv, v.vnd), row + ((x - row_x0) * sstride + k0)),
                v.ones, &vmin, &vidx, &kv);
  }
  for (; x <= body_end; ++x) {
    const int k0 = c.k0 + (x - c.x_begin);
    RightStep32(_mm512_loadu_si512(row + static_cast<size_t>(x - row_x0) * stride + k0), v.ones, &vmin, &vidx, &kv);
  }
  for (; x <= x_to; ++x) {
    const int k0 = c.k0 + (x - c.x_begin);
    RightStep32(_mm512_mask_loadu_epi16(v.vff, _mm512_cmplt_epu16_mask(kv, v.vnd), row + ((x - row_x0) * sstride + k0)),
                v.ones, &vmin, &vidx, &kv);
  }
  *vmin_io = vmin;
  *vidx_io = vidx;
}

STEREO_TARGET_AVX512 inline void RightChunkBest32(const uint16_t* row, int width, int nd, size_t stride, int chunk,
                                                  const RightRowConstants& v, uint16_t* index) {
  const int q0 = 32 * chunk;
  const RightChunk c = RightChunkPixels(width, nd, q0, 32);
  __m512i vmin = v.vff, vidx = v.vff;  // vidx: kNoIndex
  RightChunkSteps32(row, 0, nd, stride, c, c.x_begin, c.x_end, v, &vmin, &vidx);
  _mm512_storeu_si512(index + q0, vidx);
}

// One pixel of a chunk pair (below) with both chunks' lanes masked to the curve.
STEREO_TARGET_AVX512 inline void RightPairMaskedStep(const uint16_t* at, const RightRowConstants& v, __m512i* vmin0,
                                                     __m512i* vidx0, __m512i* kv0, __m512i* vmin1, __m512i* vidx1,
                                                     __m512i* kv1) {
  RightStep32(_mm512_mask_loadu_epi16(v.vff, _mm512_cmplt_epu16_mask(*kv0, v.vnd), at), v.ones, vmin0, vidx0, kv0);
  RightStep32(_mm512_mask_loadu_epi16(v.vff, _mm512_cmplt_epu16_mask(*kv1, v.vnd), at + 32), v.ones, vmin1, vidx1,
              kv1);
}

// Chunks `chunk` and `chunk + 1` (both inside the row) in one pass over their pixels: each pixel
// x reads 64 contiguous values, candidates k0 .. k0 + 63 with k0 = q0 - (W-1-x). Outside a chunk's
// own pixels all its lanes lie outside [0, nd) and are masked, so each chunk sees what
// RightChunkBest32 gives it, and x ascending still visits each q's k ascending. The body (all 64
// lanes inside the curve) loads without masks.
STEREO_TARGET_AVX512 inline void RightChunkPairBest32(const uint16_t* row, int width, int nd, size_t stride, int chunk,
                                                      const RightRowConstants& v, uint16_t* index) {
  const int q0 = 32 * chunk;
  const int x_begin = RightChunkPixels(width, nd, q0 + 32, 32).x_begin;  // the second chunk starts first
  const int x_end = RightChunkPixels(width, nd, q0, 32).x_end;
  const ptrdiff_t sstride = static_cast<ptrdiff_t>(stride);
  const int k_begin = q0 - (width - 1 - x_begin);
  __m512i vmin0 = v.vff, vidx0 = v.vff, vmin1 = v.vff, vidx1 = v.vff;
  __m512i kv0 = _mm512_add_epi16(_mm512_set1_epi16(static_cast<short>(k_begin)), v.lanes);
  __m512i kv1 = _mm512_add_epi16(kv0, _mm512_set1_epi16(32));
  // The body: k0 >= 0 and k0 + 64 <= nd.
  const int body_begin = std::clamp(width - 1 - q0, x_begin, x_end + 1);
  const int body_end = std::clamp(width - 1 - q0 + nd - 64, body_begin - 1, x_end);  // inclusive
  int x = x_begin;
  for (; x < body_begin; ++x) {
    RightPairMaskedStep(row + (x * sstride + (q0 - (width - 1 - x))), v, &vmin0, &vidx0, &kv0, &vmin1, &vidx1, &kv1);
  }
  for (; x <= body_end; ++x) {
    const uint16_t* at = row + static_cast<size_t>(x) * stride + (q0 - (width - 1 - x));
    RightStep32(_mm512_loadu_si512(at), v.ones, &vmin0, &vidx0, &kv0);
    RightStep32(_mm512_loadu_si512(at + 32), v.ones, &vmin1, &vidx1, &kv1);
  }
  for (; x <= x_end; ++x) {
    RightPairMaskedStep(row + (x * sstride + (q0 - (width - 1 - x))), v, &vmin0, &vidx0, &kv0, &vmin1, &vidx1, &kv1);
  }
  _mm512_storeu_si512(index + q0, vidx0);
  _mm512_storeu_si512(index + q0 + 32, vidx1);
}

// From this many candidates on, chunks go in pairs. A chunk's pass reads (nd + 31) pixels' 64
// bytes, each load split over two cache lines: from nd ~ 352 on (~48 KB) that no longer stays
// in L1 for the next chunk, which reads the other half of each second line; a pair reads three
// lines a pixel instead of four, in one pass. Measured (Zen 5 class, one row hot, us): W = 2964,
// nd = 512: 67 -> 51, 448: 52 -> 42, 384: 43 -> 37, but 320: 29 -> 32 and 256: level; W = 1500,
// nd = 256: 11.2 -> 11.6; nd = 128: level.
constexpr int kRightPairMinDisparities = 352;

// The right view's indices of one row, as RightRowBestChunked16 (wta.cc) computes them, 32
// output positions q per register.
STEREO_TARGET_AVX512 inline void RightRowBestChunked32(const uint16_t* row, int width, int nd, size_t stride,
                                                       std::vector<uint16_t>* index) {
  const int span = width + nd - 1;
  const int chunks = (span + 31) / 32;
  index->resize(static_cast<size_t>(chunks) * 32);
  const RightRowConstants v = MakeRightRowConstants(nd);
  int chunk = 0;
  if (nd >= kRightPairMinDisparities) {
    for (; chunk + 1 < chunks; chunk += 2) RightChunkPairBest32(row, width, nd, stride, chunk, v, index->data());
  }
  for (; chunk < chunks; ++chunk) RightChunkBest32(row, width, nd, stride, chunk, v, index->data());
}

}  // namespace
}  // namespace stereo::aggregation

STEREO_IGNORE_GCC105593_END
#endif  // STEREO_SIMD_X86
