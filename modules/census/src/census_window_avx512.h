// Private to census_transform.cc, which includes it inside its GCC 105593 warning guard: the
// AVX-512 plain Census transform for windows known at compile time (the 9x7 default and 9x9),
// reading rows padded to an aligned layout.
#pragma once

#include <algorithm>
#include <cstdint>
#include <utility>

#include "stereo/core/simd.h"  // STEREO_SIMD_X86 and the target attributes (the includer has <immintrin.h>)

namespace stereo::census {
namespace {

constexpr int kAlignedPad = 16;  // columns each side of the window kernel's padded rows

#ifdef STEREO_SIMD_X86
// Plain Census with a window known at compile time (the 9x7 default), 16 pixels per register,
// from aligned loads only: the rows are padded so that pixel 0 of every row is 64-byte aligned
// with kAlignedPad columns on each side, each window row takes three aligned loads (x - 16,
// x, x + 16) and its kW shifted neighbours come from VALIGND. TransformAvx512's per-bit
// unaligned loads split a cache line 15 times in 16 and were what bound it (KITTI 9x7, one
// thread: ~1.6 -> ~0.5 ms per image). A bit goes in with a masked OR of its constant, so the
// bits need no order; two accumulators per 32-bit part (even and odd window rows) halve the
// dependency chains. Same bits as TransformAvx512 and TransformScalar (census_transform.cc).
template <int kDx>
STEREO_TARGET_AVX512 inline __attribute__((always_inline)) __m512 ShiftedRow(__m512 left, __m512 mid,
                                                                             __m512 right) {
  // Lane l: the pixel at x + l + kDx, from the aligned blocks at x - 16, x and x + 16.
  if constexpr (kDx == 0) {
    return mid;
  } else if constexpr (kDx < 0) {
    return _mm512_castsi512_ps(_mm512_alignr_epi32(_mm512_castps_si512(mid), _mm512_castps_si512(left), 16 + kDx));
  } else {
    return _mm512_castsi512_ps(_mm512_alignr_epi32(_mm512_castps_si512(right), _mm512_castps_si512(mid), kDx));
  }
}

template <int kW, int kH, int kRow, int kCol>
STEREO_TARGET_AVX512 inline __attribute__((always_inline)) void WindowBit(__m512 left, __m512 mid, __m512 right,
                                                                          __m512 centre, __m512i* acc) {
  constexpr int kPos = kRow * kW + kCol, kCentre = (kH / 2) * kW + kW / 2;
  if constexpr (kPos != kCentre) {
    constexpr int kBit = kPos < kCentre ? kPos : kPos - 1;  // row-major, the centre skipped
    constexpr int kSlot = (kBit / 32) * 2 + (kRow & 1);
    const __mmask16 holds = _mm512_cmp_ps_mask(ShiftedRow<kCol - kW / 2>(left, mid, right), centre, _CMP_LT_OQ);
    acc[kSlot] = _mm512_mask_or_epi32(acc[kSlot], holds, acc[kSlot], _mm512_set1_epi32(static_cast<int>(1u << (kBit % 32))));
  }
}

template <int kW, int kH, int kRow, int... kCols>
STEREO_TARGET_AVX512 inline __attribute__((always_inline)) void WindowRow(const float* row, __m512 centre, __m512i* acc,
                                                                          std::integer_sequence<int, kCols...>) {
  const __m512 left = _mm512_load_ps(row - 16), mid = _mm512_load_ps(row), right = _mm512_load_ps(row + 16);
  (WindowBit<kW, kH, kRow, kCols>(left, mid, right, centre, acc), ...);
}

template <int kW, int kH, int... kRows>
STEREO_TARGET_AVX512 inline __attribute__((always_inline)) void WindowRows(const float* p, long stride, __m512 centre,
                                                                           __m512i* acc, std::integer_sequence<int, kRows...>) {
  (WindowRow<kW, kH, kRows>(p + (kRows - kH / 2) * stride, centre, acc, std::make_integer_sequence<int, kW>{}), ...);
}

// All pixels of one row; `centre` is the row's pixel 0 in the aligned padded image, whose rows
// hold at least kAlignedPad columns before it and width rounded up to 16 plus kAlignedPad from
// it, so the last block reads only padding past the image and stores its valid pixels masked.
template <int kW, int kH>
STEREO_TARGET_AVX512 int TransformWindowAvx512(const float* centre, long stride, int width, uint64_t* const* dst) {
  static_assert(kW / 2 < kAlignedPad && kW * kH - 1 <= 96, "window must fit the aligned pad and three parts");
  constexpr int kParts = (kW * kH - 1 + 31) / 32;
  const __m512i order0 = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
  const __m512i order1 = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
  for (int x = 0; x < width; x += 16) {
    const float* p = centre + x;
    __m512i acc[6];
    for (__m512i& a : acc) a = _mm512_setzero_si512();
    WindowRows<kW, kH>(p, stride, _mm512_load_ps(p), acc, std::make_integer_sequence<int, kH>{});
    // Pixels x .. x + 7 and x + 8 .. x + 15 that lie in the image.
    const int valid = std::min(16, width - x);
    const __mmask8 first = static_cast<__mmask8>((1u << std::min(valid, 8)) - 1);
    const __mmask8 second = static_cast<__mmask8>((1u << std::max(valid - 8, 0)) - 1);
    const __m512i part0 = _mm512_or_si512(acc[0], acc[1]);
    const __m512i part1 = _mm512_or_si512(acc[2], acc[3]);
    const __m512i lo = _mm512_unpacklo_epi32(part0, part1);
    const __m512i hi = _mm512_unpackhi_epi32(part0, part1);
    _mm512_mask_storeu_epi64(dst[0] + x, first, _mm512_permutex2var_epi64(lo, order0, hi));
    _mm512_mask_storeu_epi64(dst[0] + x + 8, second, _mm512_permutex2var_epi64(lo, order1, hi));
    if constexpr (kParts == 3) {
      const __m512i part2 = _mm512_or_si512(acc[4], acc[5]);
      _mm512_mask_storeu_epi64(dst[1] + x, first, _mm512_cvtepu32_epi64(_mm512_castsi512_si256(part2)));
      _mm512_mask_storeu_epi64(dst[1] + x + 8, second, _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64(part2, 1)));
    }
  }
  return width;
}

// The windows TransformWindowAvx512 is compiled for, or null.
using WindowKernel = int (*)(const float*, long, int, uint64_t* const*);
WindowKernel WindowKernelFor(int w, int h) {
  if (w == 9 && h == 7) return &TransformWindowAvx512<9, 7>;
  if (w == 9 && h == 9) return &TransformWindowAvx512<9, 9>;
  return nullptr;
}
#endif

}  // namespace
}  // namespace stereo::census
