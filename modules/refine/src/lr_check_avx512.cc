// The AVX-512 forms of lr_check_rows.h: 16 pixels per instruction, the same float expressions
// as the scalar forms (lr_check.cc), so the same bits.
//   RowHits: per right pixel, its candidates' interval [lo, hi] as the scalar form clamps it, the
//   exact test |c - dR| <= max_diff on each candidate (the passing ones are contiguous, since
//   float(c) - dR never decreases as c grows), and the passing interval of left pixels set by
//   plain byte stores: no read-modify-write chains and no branch whose trip count depends on
//   dR (the scalar form's costs).
//   RowClassify: round half away from zero as trunc plus a carry (std::round is a library
//   call), the right disparity fetched by a masked gather.
#include "lr_check_rows.h"

#include <algorithm>
#include <climits>

#include "stereo/core/disparity_map.h"
#include "stereo/core/frame.h"
#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include "round_half_away_avx512.h"

STEREO_IGNORE_GCC105593_BEGIN
#endif

namespace stereo::refine::internal {

#ifdef STEREO_SIMD_X86
namespace {

constexpr int kLanes = 16;

// Finite lanes of v (not NaN, not +-Inf: fpclass 0x01 QNaN, 0x08 +Inf, 0x10 -Inf, 0x80 SNaN).
STEREO_TARGET_AVX512 inline __mmask16 Finite(__mmask16 lanes, __m512 v) {
  return lanes & static_cast<__mmask16>(~_mm512_fpclass_ps_mask(v, 0x99));
}

}  // namespace

bool HaveLrRowsAvx512() { return true; }

STEREO_TARGET_AVX512 void RowHitsAvx512(const LrRow& row, unsigned char* hit) {
  const int width = row.width;
  std::fill(hit, hit + width + 1, 0);
  const __m512 vm = _mm512_set1_ps(row.max_diff), vneg_m = _mm512_set1_ps(-row.max_diff);
  const __m512 one = _mm512_set1_ps(1.0f);
  const __m512 vmin_d = _mm512_set1_ps(static_cast<float>(row.min_disparity));
  const __m512 vmax_c = _mm512_set1_ps(static_cast<float>(row.max_disparity - 1));
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  // Double-buffered: a group's intervals are stored by vector and set by the scalar loop one
  // group later, once the stores can be read back without a store-forwarding stall.
  alignas(64) int32_t starts[2][kLanes], ends[2][kLanes];
  int pending = 0;  // lanes of the previous group still to set
  for (int x0 = 0; x0 < width; x0 += kLanes) {
    const __mmask16 lanes = simd::FirstLanes16(width - x0);
    const __m512 dr = _mm512_maskz_loadu_ps(lanes, row.right + x0);
    const __m512i xr = _mm512_add_epi32(_mm512_set1_epi32(x0), iota);
    // As the scalar form: lo = max(ceil(dR - m) - 1, min_d, -xr), hi = min(floor(dR + m) + 1,
    // max_d - 1, W - 1 - xr), all in float (the int casts only once lo <= hi bounds them).
    const __m512 lo = _mm512_max_ps(
        _mm512_max_ps(_mm512_sub_ps(_mm512_roundscale_ps(_mm512_sub_ps(dr, vm), _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC), one),
                      vmin_d),
        _mm512_cvtepi32_ps(_mm512_sub_epi32(_mm512_setzero_si512(), xr)));
    const __m512 hi = _mm512_min_ps(
        _mm512_min_ps(_mm512_add_ps(_mm512_roundscale_ps(_mm512_add_ps(dr, vm), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC), one),
                      vmax_c),
        _mm512_cvtepi32_ps(_mm512_sub_epi32(_mm512_set1_epi32(width - 1), xr)));
    const __mmask16 ok = _mm512_mask_cmp_ps_mask(Finite(lanes, dr), lo, hi, _CMP_LE_OQ);
    const __m512i lo_i = _mm512_maskz_cvttps_epi32(ok, lo);
    const __m512i hi_i = _mm512_mask_cvttps_epi32(_mm512_set1_epi32(-1), ok, hi);
    const int count = _mm512_reduce_max_epi32(_mm512_sub_epi32(hi_i, lo_i)) + 1;
    __m512i first = _mm512_set1_epi32(INT_MAX), last = _mm512_set1_epi32(INT_MIN);
    __m512i c = lo_i;
    for (int q = 0; q < count; ++q, c = _mm512_add_epi32(c, _mm512_set1_epi32(1))) {
      const __mmask16 in = _mm512_mask_cmple_epi32_mask(ok, c, hi_i);
      const __m512 f = _mm512_sub_ps(_mm512_cvtepi32_ps(c), dr);
      // |f| <= m exactly when -m <= f <= m (negation is exact).
      const __mmask16 pass = _mm512_mask_cmp_ps_mask(_mm512_mask_cmp_ps_mask(in, f, vm, _CMP_LE_OQ), f, vneg_m, _CMP_GE_OQ);
      first = _mm512_mask_min_epi32(first, pass, first, c);
      last = _mm512_mask_max_epi32(last, pass, last, c);
    }
    // Left pixels [xr + first, xr + last] are hit. Mostly 2 or 3 of them (4 or more only for
    // max_diff >= 1.5): three byte stores cover up to 3 with no branch; a right pixel without
    // any marks the spare byte hit[width].
    const __mmask16 any = _mm512_cmple_epi32_mask(first, last);
    const int slot = (x0 / kLanes) & 1;
    _mm512_store_si512(starts[slot], _mm512_mask_add_epi32(_mm512_set1_epi32(width), any, xr, first));
    _mm512_store_si512(ends[slot], _mm512_mask_add_epi32(_mm512_set1_epi32(width), any, xr, last));
    SetHits(starts[slot ^ 1], ends[slot ^ 1], pending, hit);
    pending = std::min(kLanes, width - x0);
  }
  const int last_slot = ((width - 1) / kLanes) & 1;
  SetHits(starts[last_slot], ends[last_slot], pending, hit);
}

STEREO_TARGET_AVX512 void RowClassifyAvx512(const LrRow& row, const unsigned char* hit) {
  const int width = row.width;
  const __m512 vm = _mm512_set1_ps(row.max_diff);
  const __m512 vwidth = _mm512_set1_ps(static_cast<float>(width)), zero = _mm512_setzero_ps();
  const __m512 invalid = _mm512_set1_ps(DisparityMap::kInvalid);
  const __m512 iota = _mm512_setr_ps(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m128i consistent_class = _mm_set1_epi8(static_cast<char>(kConsistent));
  const __m128i occlusion_class = _mm_set1_epi8(static_cast<char>(kOcclusion));
  const __m128i mismatch_class = _mm_set1_epi8(static_cast<char>(kMismatch));
  for (int x0 = 0; x0 < width; x0 += kLanes) {
    const __mmask16 lanes = simd::FirstLanes16(width - x0);
    const __m512 d = _mm512_maskz_loadu_ps(lanes, row.left + x0);
    const __mmask16 valid = Finite(lanes, d);
    // xr = std::round(x - d).
    const __m512 v = _mm512_sub_ps(_mm512_add_ps(_mm512_set1_ps(static_cast<float>(x0)), iota), d);
    const __m512 xr = RoundHalfAwayAvx512(v);
    const __mmask16 inside = _mm512_mask_cmp_ps_mask(_mm512_mask_cmp_ps_mask(valid, xr, zero, _CMP_GE_OQ), xr, vwidth, _CMP_LT_OQ);
    const __m512i index = _mm512_maskz_cvttps_epi32(inside, xr);
    const __m512 dr = _mm512_mask_i32gather_ps(zero, inside, index, row.right, 4);
    const __mmask16 consistent =
        _mm512_mask_cmp_ps_mask(Finite(inside, dr), _mm512_abs_ps(_mm512_sub_ps(d, dr)), vm, _CMP_LE_OQ);
    _mm512_mask_storeu_ps(row.left + x0, lanes, _mm512_mask_mov_ps(invalid, consistent, d));
    const __m128i hits = _mm_maskz_loadu_epi8(lanes, hit + x0);
    __m128i classes = _mm_mask_blend_epi8(_mm_test_epi8_mask(hits, hits), occlusion_class, mismatch_class);
    classes = _mm_mask_blend_epi8(consistent, classes, consistent_class);
    _mm_mask_storeu_epi8(row.classes + x0, lanes, classes);
  }
}

#else

bool HaveLrRowsAvx512() { return false; }
void RowHitsAvx512(const LrRow& row, unsigned char* hit) { RowHitsScalar(row, hit); }
void RowClassifyAvx512(const LrRow& row, const unsigned char* hit) { RowClassifyScalar(row, hit); }

#endif

}  // namespace stereo::refine::internal

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_END
#endif
