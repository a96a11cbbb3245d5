// The AVX2 per-cell steps of cbca's prefix-sum line stages (cbca_line.h), chosen at run time
// where ActiveSimd() is avx2 (they were inline code under #if __AVX2__ before, so a portable
// build never ran them and a native one ran them under STEREO_SIMD=scalar too). Two or four
// disparities per instruction, the same double operations per disparity as the scalar forms
// (cbca_line.h), so the same bits; a tail runs the scalar form. The helpers are always_inline
// functions with the same target, never lambdas (a lambda does not inherit the target).
#include "cbca_line.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cfloat>
#include <cstdint>
#include <cstring>

namespace stereo::aggregation::cbca_internal {
namespace {

#define STEREO_AVX2_INLINE STEREO_TARGET_AVX2 __attribute__((always_inline)) inline

// Prefix entry `next` = entry `prev` + cell c (nd values; weight 1 when computable).
STEREO_TARGET_AVX2 void AddValues(const float* __restrict c, const double* __restrict prev,
                      double* __restrict next, int nd) {
  int k = 0;
  const __m128 hi = _mm_set1_ps(FLT_MAX), lo = _mm_set1_ps(-FLT_MAX), one = _mm_set1_ps(1.0f);
  for (; k + 2 <= nd; k += 2) {
    // Two floats via movq (an unaligned 64-bit load; _mm_load_sd would read them as a double
    // that need not be 8-byte aligned, which UBSan rightly flags).
    __m128 v = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(c + k)));
    // NaN, +-FLT_MAX and +-inf weigh 0 and add +0.0, as the scalar rule does.
    const __m128 ok = _mm_and_ps(_mm_cmplt_ps(v, hi), _mm_cmpgt_ps(v, lo));
    const __m128d vd = _mm_cvtps_pd(_mm_and_ps(v, ok)), wd = _mm_cvtps_pd(_mm_and_ps(ok, one));
    _mm_storeu_pd(next + 2 * k, _mm_add_pd(_mm_loadu_pd(prev + 2 * k), _mm_unpacklo_pd(vd, wd)));
    _mm_storeu_pd(next + 2 * k + 2,
                  _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 2), _mm_unpackhi_pd(vd, wd)));
  }
  AddValuesFrom(k, c, prev, next, nd);
}

// Prefix entry `next` = entry `prev` + stage-1 sums c and counts n. A stage-1 sum of an empty
// segment is +0.0, so adding it unconditionally is exact.
template <typename CountT>
STEREO_TARGET_AVX2 void AddSums(const float* __restrict c, const CountT* __restrict n,
                    const double* __restrict prev, double* __restrict next, int nd) {
  int k = 0;
  for (; k + 4 <= nd; k += 4) {
    __m128i n4;
    if constexpr (sizeof(CountT) == 1) {
      int32_t bytes;
      std::memcpy(&bytes, n + k, 4);
      n4 = _mm_cvtepu8_epi32(_mm_cvtsi32_si128(bytes));
    } else {
      n4 = _mm_cvtepu16_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(n + k)));
    }
    const __m256d v = _mm256_cvtps_pd(_mm_loadu_ps(c + k)), w = _mm256_cvtepi32_pd(n4);
    // unpack pairs lanes as (k, k+2 | k+1, k+3); the 128-bit halves are stored where they belong.
    const __m256d lo = _mm256_unpacklo_pd(v, w), hi = _mm256_unpackhi_pd(v, w);
    const __m128d p0 = _mm256_castpd256_pd128(lo), p1 = _mm256_castpd256_pd128(hi);
    const __m128d p2 = _mm256_extractf128_pd(lo, 1), p3 = _mm256_extractf128_pd(hi, 1);
    _mm_storeu_pd(next + 2 * k, _mm_add_pd(_mm_loadu_pd(prev + 2 * k), p0));
    _mm_storeu_pd(next + 2 * k + 2, _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 2), p1));
    _mm_storeu_pd(next + 2 * k + 4, _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 4), p2));
    _mm_storeu_pd(next + 2 * k + 6, _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 6), p3));
  }
  AddSumsFrom(k, c, n, prev, next, nd);
}

// Ring offsets of entries (i - lo) and (i + hi + 1) for every k, where lo = min(lo0, far_lo[k]),
// hi = min(hi0, far_hi[k]).
STEREO_TARGET_AVX2 void SegmentOffsets(int i, int lo0, int hi0, const int16_t* __restrict far_lo,
                           const int16_t* __restrict far_hi, int nd, int ring_mask,
                           int32_t* __restrict off_lo, int32_t* __restrict off_hi) {
  int k = 0;
  const int row = 2 * nd;
  const __m128i lo0v = _mm_set1_epi16(static_cast<int16_t>(lo0));
  const __m128i hi0v = _mm_set1_epi16(static_cast<int16_t>(hi0));
  const __m128i iv = _mm_set1_epi32(i), i1v = _mm_set1_epi32(i + 1);
  const __m128i maskv = _mm_set1_epi32(ring_mask), rowv = _mm_set1_epi32(row);
  __m128i col = _mm_setr_epi32(0, 2, 4, 6);
  const __m128i col_step = _mm_set1_epi32(8);
  for (; k + 8 <= nd; k += 8) {
    const __m128i lo8 = _mm_min_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(far_lo + k)), lo0v);
    const __m128i hi8 = _mm_min_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(far_hi + k)), hi0v);
    for (int half = 0; half < 2; ++half) {
      const __m128i lo4 = _mm_cvtepi16_epi32(half ? _mm_srli_si128(lo8, 8) : lo8);
      const __m128i hi4 = _mm_cvtepi16_epi32(half ? _mm_srli_si128(hi8, 8) : hi8);
      const __m128i a = _mm_and_si128(_mm_sub_epi32(iv, lo4), maskv);
      const __m128i b = _mm_and_si128(_mm_add_epi32(i1v, hi4), maskv);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(off_lo + k + 4 * half),
                       _mm_add_epi32(_mm_mullo_epi32(a, rowv), col));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(off_hi + k + 4 * half),
                       _mm_add_epi32(_mm_mullo_epi32(b, rowv), col));
      col = _mm_add_epi32(col, col_step);
    }
  }
  SegmentOffsetsFrom(k, i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
}

// Segment pairs (sum, count) of disparities k..k+3 as ring entry pair at off_hi minus the one at
// off_lo: p0 = (s_k, n_k, s_k+1, n_k+1), p1 = (s_k+2, n_k+2, s_k+3, n_k+3).
STEREO_AVX2_INLINE __m128d SegmentPair(const double* __restrict ring, int32_t lo, int32_t hi) {
  return _mm_sub_pd(_mm_loadu_pd(ring + hi), _mm_loadu_pd(ring + lo));
}
STEREO_AVX2_INLINE void Segments4(const double* __restrict ring, const int32_t* __restrict off_lo,
                      const int32_t* __restrict off_hi, int k, __m256d* p0, __m256d* p1) {
  *p0 = _mm256_insertf128_pd(_mm256_castpd128_pd256(SegmentPair(ring, off_lo[k], off_hi[k])),
                             SegmentPair(ring, off_lo[k + 1], off_hi[k + 1]), 1);
  *p1 = _mm256_insertf128_pd(_mm256_castpd128_pd256(SegmentPair(ring, off_lo[k + 2], off_hi[k + 2])),
                             SegmentPair(ring, off_lo[k + 3], off_hi[k + 3]), 1);
}

// Stage-1 output of one cell from its segments: float sums and counts.
template <typename CountT>
STEREO_TARGET_AVX2 void StoreSums(const double* __restrict ring, const int32_t* __restrict off_lo,
               const int32_t* __restrict off_hi, int nd, float* __restrict c,
               CountT* __restrict n) {
  int k = 0;
  for (; k + 4 <= nd; k += 4) {
    __m256d p0, p1;
    Segments4(ring, off_lo, off_hi, k, &p0, &p1);
    // unpack gives lanes in the order k, k+2, k+1, k+3; the 32-bit shuffles restore it.
    const __m128 sf = _mm256_cvtpd_ps(_mm256_unpacklo_pd(p0, p1));
    _mm_storeu_ps(c + k, _mm_shuffle_ps(sf, sf, _MM_SHUFFLE(3, 1, 2, 0)));
    __m128i ni = _mm256_cvttpd_epi32(_mm256_unpackhi_pd(p0, p1));
    ni = _mm_shuffle_epi32(ni, _MM_SHUFFLE(3, 1, 2, 0));
    if constexpr (sizeof(CountT) == 1) {
      const int32_t packed = _mm_cvtsi128_si32(_mm_packus_epi16(_mm_packs_epi32(ni, ni), ni));
      std::memcpy(n + k, &packed, 4);
    } else {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(n + k), _mm_packus_epi32(ni, ni));
    }
  }
  StoreSumsFrom(k, ring, off_lo, off_hi, nd, c, n);
}

// Stage-2 output of one cell: means, `empty` where the count is 0.
STEREO_TARGET_AVX2 void StoreMeans(const double* __restrict ring, const int32_t* __restrict off_lo,
                const int32_t* __restrict off_hi, int nd, float empty, float* __restrict c) {
  int k = 0;
  const __m128 emptyv = _mm_set1_ps(empty), zero = _mm_setzero_ps();
  for (; k + 4 <= nd; k += 4) {
    __m256d p0, p1;
    Segments4(ring, off_lo, off_hi, k, &p0, &p1);
    const __m256d sum = _mm256_unpacklo_pd(p0, p1), count = _mm256_unpackhi_pd(p0, p1);
    // Double quotient rounded once to float, as static_cast<float>(sum / count); 0 / 0 lanes
    // are replaced by `empty`.
    const __m128 q = _mm256_cvtpd_ps(_mm256_div_pd(sum, count));
    const __m128 nonempty = _mm_cmpgt_ps(_mm256_cvtpd_ps(count), zero);
    const __m128 r = _mm_blendv_ps(emptyv, q, nonempty);
    _mm_storeu_ps(c + k, _mm_shuffle_ps(r, r, _MM_SHUFFLE(3, 1, 2, 0)));
  }
  StoreMeansFrom(k, ring, off_lo, off_hi, nd, empty, c);
}

}  // namespace

const LineKernels* Avx2LineKernels() {
  static const LineKernels kernels{AddValues,      AddSums<uint8_t>,    AddSums<uint16_t>,
                                   SegmentOffsets, StoreSums<uint8_t>, StoreSums<uint16_t>,
                                   StoreMeans};
  return &kernels;
}

}  // namespace stereo::aggregation::cbca_internal

#else

namespace stereo::aggregation::cbca_internal {
const LineKernels* Avx2LineKernels() { return nullptr; }
}  // namespace stereo::aggregation::cbca_internal

#endif
