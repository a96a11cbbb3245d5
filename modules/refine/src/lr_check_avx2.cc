// The AVX2 forms of lr_check_rows.h: lr_check_avx512.cc's algorithm on 8 pixels per instruction
// (the same float expressions as the scalar forms in lr_check.cc, so the same bits), for CPUs
// without AVX-512; a row's last width % 8 pixels take the scalar forms. Under STEREO_SIMD=avx2
// the scalar rows were ~7 % of the fused census > sgm > wta > lr_check kernel's time at KITTI
// size (std::round is a library call, and the hit loop's trip count follows the disparity).
#include "lr_check_rows.h"

#include <algorithm>
#include <climits>
#include <cstdint>

#include "stereo/core/disparity_map.h"
#include "stereo/core/frame.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

namespace stereo::refine::internal {

#ifdef STEREO_SIMD_X86
namespace {

constexpr int kLanes = 8;

// All-ones in the lanes of v that are finite (exponent not all ones: not NaN, not +-Inf).
STEREO_TARGET_AVX2 inline __m256i Finite(__m256 v) {
  const __m256i exponent = _mm256_set1_epi32(0x7F800000);
  const __m256i e = _mm256_and_si256(_mm256_castps_si256(v), exponent);
  return _mm256_xor_si256(_mm256_cmpeq_epi32(e, exponent), _mm256_set1_epi32(-1));
}

STEREO_TARGET_AVX2 inline __m256i LessOrEqual(__m256 a, __m256 b) {
  return _mm256_castps_si256(_mm256_cmp_ps(a, b, _CMP_LE_OQ));
}

}  // namespace

bool HaveLrRowsAvx2() { return true; }

STEREO_TARGET_AVX2 void RowHitsAvx2(const LrRow& row, unsigned char* hit) {
  const int width = row.width, full = width / kLanes * kLanes;
  std::fill(hit, hit + width + 1, 0);
  const __m256 vm = _mm256_set1_ps(row.max_diff), vneg_m = _mm256_set1_ps(-row.max_diff);
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 vmin_d = _mm256_set1_ps(static_cast<float>(row.min_disparity));
  const __m256 vmax_c = _mm256_set1_ps(static_cast<float>(row.max_disparity - 1));
  const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i ones = _mm256_set1_epi32(1);
  // Double-buffered as in the AVX-512 form: a group's intervals are set one group later.
  alignas(32) int32_t starts[2][kLanes], ends[2][kLanes];
  bool pending = false;
  for (int x0 = 0; x0 < full; x0 += kLanes) {
    const __m256 dr = _mm256_loadu_ps(row.right + x0);
    const __m256i xr = _mm256_add_epi32(_mm256_set1_epi32(x0), iota);
    // lo = max(ceil(dR - m) - 1, min_d, -xr), hi = min(floor(dR + m) + 1, max_d - 1, W - 1 - xr).
    const __m256 lo = _mm256_max_ps(
        _mm256_max_ps(_mm256_sub_ps(_mm256_round_ps(_mm256_sub_ps(dr, vm), _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC), one),
                      vmin_d),
        _mm256_cvtepi32_ps(_mm256_sub_epi32(_mm256_setzero_si256(), xr)));
    const __m256 hi = _mm256_min_ps(
        _mm256_min_ps(_mm256_add_ps(_mm256_round_ps(_mm256_add_ps(dr, vm), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC), one),
                      vmax_c),
        _mm256_cvtepi32_ps(_mm256_sub_epi32(_mm256_set1_epi32(width - 1), xr)));
    const __m256i ok = _mm256_and_si256(Finite(dr), LessOrEqual(lo, hi));
    const __m256i lo_i = _mm256_and_si256(ok, _mm256_cvttps_epi32(lo));
    const __m256i hi_i = _mm256_blendv_epi8(_mm256_set1_epi32(-1), _mm256_cvttps_epi32(hi), ok);
    // The lanes' largest hi - lo: the candidates' loop count.
    __m256i span = _mm256_sub_epi32(hi_i, lo_i);
    span = _mm256_max_epi32(span, _mm256_permute2x128_si256(span, span, 1));
    span = _mm256_max_epi32(span, _mm256_shuffle_epi32(span, 0x4E));
    span = _mm256_max_epi32(span, _mm256_shuffle_epi32(span, 0xB1));
    const int count = _mm256_cvtsi256_si32(span) + 1;
    __m256i first = _mm256_set1_epi32(INT_MAX), last = _mm256_set1_epi32(INT_MIN);
    __m256i c = lo_i;
    for (int q = 0; q < count; ++q, c = _mm256_add_epi32(c, ones)) {
      const __m256i in = _mm256_andnot_si256(_mm256_cmpgt_epi32(c, hi_i), ok);
      const __m256 f = _mm256_sub_ps(_mm256_cvtepi32_ps(c), dr);
      // |f| <= m exactly when -m <= f <= m (negation is exact).
      const __m256i pass = _mm256_and_si256(_mm256_and_si256(in, LessOrEqual(f, vm)), LessOrEqual(vneg_m, f));
      first = _mm256_blendv_epi8(first, _mm256_min_epi32(first, c), pass);
      last = _mm256_blendv_epi8(last, _mm256_max_epi32(last, c), pass);
    }
    const __m256i any = _mm256_xor_si256(_mm256_cmpgt_epi32(first, last), _mm256_set1_epi32(-1));
    const __m256i none = _mm256_set1_epi32(width);
    const int slot = (x0 / kLanes) & 1;
    _mm256_store_si256(reinterpret_cast<__m256i*>(starts[slot]),
                       _mm256_blendv_epi8(none, _mm256_add_epi32(xr, first), any));
    _mm256_store_si256(reinterpret_cast<__m256i*>(ends[slot]), _mm256_blendv_epi8(none, _mm256_add_epi32(xr, last), any));
    if (pending) SetHits(starts[slot ^ 1], ends[slot ^ 1], kLanes, hit);
    pending = true;
  }
  if (pending) SetHits(starts[((full - 1) / kLanes) & 1], ends[((full - 1) / kLanes) & 1], kLanes, hit);
  RowHitsScalarFrom(row, full, hit);
}

STEREO_TARGET_AVX2 void RowClassifyAvx2(const LrRow& row, const unsigned char* hit) {
  const int width = row.width, full = width / kLanes * kLanes;
  const __m256 vm = _mm256_set1_ps(row.max_diff), half = _mm256_set1_ps(0.5f), one = _mm256_set1_ps(1.0f);
  const __m256 vwidth = _mm256_set1_ps(static_cast<float>(width)), zero = _mm256_setzero_ps();
  const __m256 invalid = _mm256_set1_ps(DisparityMap::kInvalid);
  const __m256 sign = _mm256_castsi256_ps(_mm256_set1_epi32(INT_MIN));
  const __m256 iota = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m128i consistent_class = _mm_set1_epi8(static_cast<char>(kConsistent));
  const __m128i occlusion_class = _mm_set1_epi8(static_cast<char>(kOcclusion));
  const __m128i mismatch_class = _mm_set1_epi8(static_cast<char>(kMismatch));
  for (int x0 = 0; x0 < full; x0 += kLanes) {
    const __m256 d = _mm256_loadu_ps(row.left + x0);
    // xr = std::round(x - d): trunc, plus one away from zero where the dropped part is >= 1/2.
    const __m256 v = _mm256_sub_ps(_mm256_add_ps(_mm256_set1_ps(static_cast<float>(x0)), iota), d);
    const __m256 t = _mm256_round_ps(v, _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC);
    const __m256 away = _mm256_cmp_ps(_mm256_andnot_ps(sign, _mm256_sub_ps(v, t)), half, _CMP_GE_OQ);
    const __m256 step = _mm256_or_ps(_mm256_and_ps(v, sign), one);
    const __m256 xr = _mm256_add_ps(t, _mm256_and_ps(away, step));
    const __m256i inside = _mm256_and_si256(
        Finite(d), _mm256_castps_si256(_mm256_and_ps(_mm256_cmp_ps(xr, zero, _CMP_GE_OQ), _mm256_cmp_ps(xr, vwidth, _CMP_LT_OQ))));
    const __m256i index = _mm256_and_si256(inside, _mm256_cvttps_epi32(xr));
    const __m256 dr = _mm256_mask_i32gather_ps(zero, row.right, index, _mm256_castsi256_ps(inside), 4);
    const __m256i consistent = _mm256_and_si256(_mm256_and_si256(inside, Finite(dr)),
                                                _mm256_castps_si256(_mm256_cmp_ps(_mm256_andnot_ps(sign, _mm256_sub_ps(d, dr)), vm, _CMP_LE_OQ)));
    _mm256_storeu_ps(row.left + x0, _mm256_blendv_ps(invalid, d, _mm256_castsi256_ps(consistent)));
    // The lanes' masks as bytes 0 / -1 (saturating packs keep them).
    const __m128i c16 = _mm_packs_epi32(_mm256_castsi256_si128(consistent), _mm256_extracti128_si256(consistent, 1));
    const __m128i c8 = _mm_packs_epi16(c16, c16);
    const __m128i no_hit = _mm_cmpeq_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(hit + x0)), _mm_setzero_si128());
    const __m128i classes = _mm_blendv_epi8(_mm_blendv_epi8(mismatch_class, occlusion_class, no_hit), consistent_class, c8);
    _mm_storel_epi64(reinterpret_cast<__m128i*>(row.classes + x0), classes);
  }
  RowClassifyScalarFrom(row, full, hit);
}

#else

bool HaveLrRowsAvx2() { return false; }
void RowHitsAvx2(const LrRow& row, unsigned char* hit) { RowHitsScalar(row, hit); }
void RowClassifyAvx2(const LrRow& row, const unsigned char* hit) { RowClassifyScalar(row, hit); }

#endif

}  // namespace stereo::refine::internal
