// The AVX-512 row of SubpixelEnhance (subpixel_rows.h).
#include "subpixel_rows.h"

#include <cstdint>

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#include "refine_util.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include "round_half_away_avx512.h"

STEREO_IGNORE_GCC105593_BEGIN
#endif

namespace stereo::refine::internal {

#ifdef STEREO_SIMD_X86
namespace {

constexpr int kFloatExact = 1 << 24;  // integers up to this magnitude are exact in float

// The parabola of 8 pixels in double, as the scalar loop: denom = minus + plus - 2 centre (2 x
// is x + x exactly), offset = clamp((minus - plus) / (2 denom), -0.5, 0.5) as std::clamp (a NaN
// stays), the result float(min_disparity + k + offset). `fit`: the lanes whose denom has the
// polarity's sign.
STEREO_TARGET_AVX512 inline __m256 Parabola8(__m256 minus_f, __m256 centre_f, __m256 plus_f, __m256i disparity,
                                             bool lower_is_better, __mmask8* fit) {
  const __m512d minus = _mm512_cvtps_pd(minus_f), centre = _mm512_cvtps_pd(centre_f), plus = _mm512_cvtps_pd(plus_f);
  const __m512d denom = _mm512_sub_pd(_mm512_add_pd(minus, plus), _mm512_add_pd(centre, centre));
  *fit = lower_is_better ? _mm512_cmp_pd_mask(denom, _mm512_setzero_pd(), _CMP_GT_OQ)
                         : _mm512_cmp_pd_mask(denom, _mm512_setzero_pd(), _CMP_LT_OQ);
  const __m512d q = _mm512_div_pd(_mm512_sub_pd(minus, plus), _mm512_add_pd(denom, denom));
  const __m512d lo = _mm512_set1_pd(-0.5), hi = _mm512_set1_pd(0.5);
  __m512d offset = _mm512_mask_blend_pd(_mm512_cmp_pd_mask(hi, q, _CMP_LT_OQ), q, hi);
  offset = _mm512_mask_blend_pd(_mm512_cmp_pd_mask(q, lo, _CMP_LT_OQ), offset, lo);
  return _mm512_cvtpd_ps(_mm512_add_pd(_mm512_cvtepi32_pd(disparity), offset));
}

// Prefetches the centre cells of the valid pixels of row block x (a gather waits on its lines
// one at a time: without these the row was slower than the scalar loop with its prefetches).
STEREO_TARGET_AVX512 inline void PrefetchBlock(const float* costs, const float* row, int x, int width,
                                               int num_disparities, __m512 first, __m512 last, __m512i vmin,
                                               __m512i lane_cells) {
  const __mmask16 lanes = simd::FirstLanes16(width - x);
  const __m512 rounded = _mm512_roundscale_ps(_mm512_maskz_loadu_ps(lanes, row + x), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  // Rounded to nearest here (only a hint: a half-way value may prefetch the neighbour line).
  const __mmask16 inside = lanes & _mm512_cmp_ps_mask(rounded, first, _CMP_GE_OQ) &
                           _mm512_cmp_ps_mask(rounded, last, _CMP_LE_OQ);
  alignas(64) int32_t cells[16];
  const int n = __builtin_popcount(inside);
  _mm512_mask_compressstoreu_epi32(cells, inside,
                                   _mm512_add_epi32(lane_cells, _mm512_sub_epi32(_mm512_cvttps_epi32(rounded), vmin)));
  const float* base = costs + static_cast<size_t>(x) * num_disparities;
  for (int i = 0; i < n; ++i) internal::PrefetchLine(base + cells[i]);
}

}  // namespace

bool SubpixelRowAvx512Fits(int min_disparity, int num_disparities) {
  const long long hi = static_cast<long long>(min_disparity) + num_disparities;
  return min_disparity >= -kFloatExact && hi <= kFloatExact && num_disparities <= (1 << 26);
}

STEREO_TARGET_AVX512 int SubpixelRowAvx512(const float* costs, int width, int num_disparities, int min_disparity,
                                           bool lower_is_better, float* row) {
  // The scalar test 1 <= round(d) - min_disparity <= num - 2 on the rounded value, whose ends
  // are exact floats (SubpixelRowAvx512Fits).
  const __m512 first = _mm512_set1_ps(static_cast<float>(min_disparity + 1));
  const __m512 last = _mm512_set1_ps(static_cast<float>(min_disparity + num_disparities - 2));
  const __m512i vmin = _mm512_set1_epi32(min_disparity);
  const __m512i lane_cells =
      _mm512_mullo_epi32(_mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15),
                         _mm512_set1_epi32(num_disparities));
  const __m512i ones = _mm512_set1_epi32(1);
  int refined = 0;
  constexpr int kBlocksAhead = 2;
  for (int b = 0; b < kBlocksAhead; ++b) {
    if (16 * b < width) PrefetchBlock(costs, row, 16 * b, width, num_disparities, first, last, vmin, lane_cells);
  }
  for (int x = 0; x < width; x += 16) {
    if (x + 16 * kBlocksAhead < width) {
      PrefetchBlock(costs, row, x + 16 * kBlocksAhead, width, num_disparities, first, last, vmin, lane_cells);
    }
    const __mmask16 lanes = simd::FirstLanes16(width - x);
    const __m512 d = _mm512_maskz_loadu_ps(lanes, row + x);
    const __m512 rounded = RoundHalfAwayAvx512(d);
    const __mmask16 inside = lanes & _mm512_cmp_ps_mask(rounded, first, _CMP_GE_OQ) &
                             _mm512_cmp_ps_mask(rounded, last, _CMP_LE_OQ);
    if (inside == 0) continue;
    const __m512i disparity = _mm512_cvttps_epi32(rounded);  // min_disparity + k
    const __m512i centre_cell = _mm512_add_epi32(lane_cells, _mm512_sub_epi32(disparity, vmin));
    const float* base = costs + static_cast<size_t>(x) * num_disparities;
    const __m512 zero = _mm512_setzero_ps();
    const __m512 minus = _mm512_mask_i32gather_ps(zero, inside, _mm512_sub_epi32(centre_cell, ones), base, 4);
    const __m512 centre = _mm512_mask_i32gather_ps(zero, inside, centre_cell, base, 4);
    const __m512 plus = _mm512_mask_i32gather_ps(zero, inside, _mm512_add_epi32(centre_cell, ones), base, 4);
    __mmask8 fit_lo, fit_hi;
    const __m256 out_lo = Parabola8(_mm512_castps512_ps256(minus), _mm512_castps512_ps256(centre),
                                    _mm512_castps512_ps256(plus), _mm512_castsi512_si256(disparity),
                                    lower_is_better, &fit_lo);
    const __m256 out_hi =
        Parabola8(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(minus), 1)),
                  _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(centre), 1)),
                  _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(plus), 1)),
                  _mm512_extracti64x4_epi64(disparity, 1), lower_is_better, &fit_hi);
    const __mmask16 done = inside & static_cast<__mmask16>(fit_lo | (static_cast<unsigned>(fit_hi) << 8));
    const __m512 out = _mm512_insertf32x8(_mm512_castps256_ps512(out_lo), out_hi, 1);
    _mm512_mask_storeu_ps(row + x, done, out);
    refined += __builtin_popcount(done);
  }
  return refined;
}

#else

bool SubpixelRowAvx512Fits(int, int) { return false; }
int SubpixelRowAvx512(const float*, int, int, int, bool, float*) { return 0; }

#endif  // STEREO_SIMD_X86

}  // namespace stereo::refine::internal

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_END
#endif
