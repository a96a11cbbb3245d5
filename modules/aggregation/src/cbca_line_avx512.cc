// The AVX-512 per-cell steps of cbca's prefix-sum line stages (cbca_line.h). Prefix entries
// pair (sum, count) per disparity, so eight disparities fill two 512-bit vectors of pairs; the
// per-disparity segment entries are fetched as 128-bit pairs (a gather is slower here) and put
// side by side. A tail of fewer than eight (offsets: sixteen) disparities runs the scalar form.
#include "cbca_line.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cfloat>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation::cbca_internal {
namespace {

// Pairs (a[j], b[j]) for j = 0..3 and j = 4..7.
STEREO_TARGET_AVX512 inline void Interleave(__m512d a, __m512d b, __m512d* lo, __m512d* hi) {
  *lo = _mm512_permutex2var_pd(a, _mm512_setr_epi64(0, 8, 1, 9, 2, 10, 3, 11), b);
  *hi = _mm512_permutex2var_pd(a, _mm512_setr_epi64(4, 12, 5, 13, 6, 14, 7, 15), b);
}

STEREO_TARGET_AVX512 inline void AddPairs(const double* prev, double* next, __m512d lo, __m512d hi) {
  _mm512_storeu_pd(next, _mm512_add_pd(_mm512_loadu_pd(prev), lo));
  _mm512_storeu_pd(next + 8, _mm512_add_pd(_mm512_loadu_pd(prev + 8), hi));
}

STEREO_TARGET_AVX512 void AddValues(const float* c, const double* prev, double* next, int nd) {
  const __m256 limit = _mm256_set1_ps(FLT_MAX);
  const __m512d one = _mm512_set1_pd(1.0);
  int k = 0;
  for (; k + 8 <= nd; k += 8) {
    const __m256 v = _mm256_loadu_ps(c + k);
    // |v| < FLT_MAX (ordered: NaN fails) is v < FLT_MAX && v > -FLT_MAX.
    const __mmask8 ok = _mm256_cmp_ps_mask(_mm256_andnot_ps(_mm256_set1_ps(-0.0f), v), limit, _CMP_LT_OQ);
    __m512d lo, hi;
    Interleave(_mm512_cvtps_pd(_mm256_maskz_mov_ps(ok, v)), _mm512_maskz_mov_pd(ok, one), &lo, &hi);
    AddPairs(prev + 2 * k, next + 2 * k, lo, hi);
  }
  AddValuesFrom(k, c, prev, next, nd);
}

template <typename CountT>
STEREO_TARGET_AVX512 void AddSums(const float* c, const CountT* n, const double* prev,
                                  double* next, int nd) {
  int k = 0;
  for (; k + 8 <= nd; k += 8) {
    __m256i n8;
    if constexpr (sizeof(CountT) == 1) {
      n8 = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(n + k)));
    } else {
      n8 = _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(n + k)));
    }
    __m512d lo, hi;
    Interleave(_mm512_cvtps_pd(_mm256_loadu_ps(c + k)), _mm512_cvtepi32_pd(n8), &lo, &hi);
    AddPairs(prev + 2 * k, next + 2 * k, lo, hi);
  }
  AddSumsFrom(k, c, n, prev, next, nd);
}

STEREO_TARGET_AVX512 void SegmentOffsets(int i, int lo0, int hi0, const int16_t* far_lo,
                                         const int16_t* far_hi, int nd, int ring_mask,
                                         int32_t* off_lo, int32_t* off_hi) {
  const int row = 2 * nd;
  const __m512i lo0v = _mm512_set1_epi32(lo0), hi0v = _mm512_set1_epi32(hi0);
  const __m512i iv = _mm512_set1_epi32(i), i1v = _mm512_set1_epi32(i + 1);
  const __m512i maskv = _mm512_set1_epi32(ring_mask), rowv = _mm512_set1_epi32(row);
  __m512i col = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i col_step = _mm512_set1_epi32(32);
  // Rings of at most 16 slots (arms <= 7): slot * row from a 16-entry table by one permute
  // instead of a multiply per vector (the same integers).
  const bool small_ring = ring_mask < 16;
  const __m512i slot_rows = _mm512_mullo_epi32(
      _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15), rowv);
  int k = 0;
  for (; k + 16 <= nd; k += 16) {
    const __m512i lo = _mm512_min_epi32(
        _mm512_cvtepi16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(far_lo + k))), lo0v);
    const __m512i hi = _mm512_min_epi32(
        _mm512_cvtepi16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(far_hi + k))), hi0v);
    const __m512i a = _mm512_and_si512(_mm512_sub_epi32(iv, lo), maskv);
    const __m512i b = _mm512_and_si512(_mm512_add_epi32(i1v, hi), maskv);
    const __m512i a_row = small_ring ? _mm512_permutexvar_epi32(a, slot_rows) : _mm512_mullo_epi32(a, rowv);
    const __m512i b_row = small_ring ? _mm512_permutexvar_epi32(b, slot_rows) : _mm512_mullo_epi32(b, rowv);
    _mm512_storeu_si512(off_lo + k, _mm512_add_epi32(a_row, col));
    _mm512_storeu_si512(off_hi + k, _mm512_add_epi32(b_row, col));
    col = _mm512_add_epi32(col, col_step);
  }
  SegmentOffsetsFrom(k, i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
}

// The ring pairs at off[0..3], side by side (a lambda would lack the target attribute).
STEREO_TARGET_AVX512 inline __m512d Pairs4(const double* ring, const int32_t* off) {
  __m512d p = _mm512_castpd128_pd512(_mm_loadu_pd(ring + off[0]));
  p = _mm512_insertf64x2(p, _mm_loadu_pd(ring + off[1]), 1);
  p = _mm512_insertf64x2(p, _mm_loadu_pd(ring + off[2]), 2);
  return _mm512_insertf64x2(p, _mm_loadu_pd(ring + off[3]), 3);
}

// The (sum, count) pairs of the segments of disparities k..k+7: sums and counts in order.
STEREO_TARGET_AVX512 inline void Segments8(const double* ring, const int32_t* off_lo,
                                           const int32_t* off_hi, int k, __m512d* sums,
                                           __m512d* counts) {
  const __m512d d0 = _mm512_sub_pd(Pairs4(ring, off_hi + k), Pairs4(ring, off_lo + k));
  const __m512d d1 = _mm512_sub_pd(Pairs4(ring, off_hi + k + 4), Pairs4(ring, off_lo + k + 4));
  *sums = _mm512_permutex2var_pd(d0, _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14), d1);
  *counts = _mm512_permutex2var_pd(d0, _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15), d1);
}

template <typename CountT>
STEREO_TARGET_AVX512 void StoreSums(const double* ring, const int32_t* off_lo,
                                    const int32_t* off_hi, int nd, float* c, CountT* n) {
  int k = 0;
  for (; k + 8 <= nd; k += 8) {
    __m512d sums, counts;
    Segments8(ring, off_lo, off_hi, k, &sums, &counts);
    _mm256_storeu_ps(c + k, _mm512_cvtpd_ps(sums));
    const __m256i n8 = _mm512_cvttpd_epi32(counts);
    if constexpr (sizeof(CountT) == 1) {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(n + k), _mm256_cvtepi32_epi8(n8));
    } else {
      _mm_storeu_si128(reinterpret_cast<__m128i*>(n + k), _mm256_cvtepi32_epi16(n8));
    }
  }
  StoreSumsFrom(k, ring, off_lo, off_hi, nd, c, n);
}

STEREO_TARGET_AVX512 void StoreMeans(const double* ring, const int32_t* off_lo,
                                     const int32_t* off_hi, int nd, float empty, float* c) {
  const __m256 emptyv = _mm256_set1_ps(empty);
  int k = 0;
  for (; k + 8 <= nd; k += 8) {
    __m512d sums, counts;
    Segments8(ring, off_lo, off_hi, k, &sums, &counts);
    const __mmask8 nonempty = _mm512_cmp_pd_mask(counts, _mm512_setzero_pd(), _CMP_GT_OQ);
    // Double quotient rounded once to float, as static_cast<float>(sum / count).
    const __m256 q = _mm512_cvtpd_ps(_mm512_maskz_div_pd(nonempty, sums, counts));
    _mm256_storeu_ps(c + k, _mm256_mask_blend_ps(nonempty, emptyv, q));
  }
  StoreMeansFrom(k, ring, off_lo, off_hi, nd, empty, c);
}

}  // namespace

const LineKernels* Avx512LineKernels() {
  static const LineKernels kernels{AddValues,      AddSums<uint8_t>,    AddSums<uint16_t>,
                                   SegmentOffsets, StoreSums<uint8_t>, StoreSums<uint16_t>,
                                   StoreMeans};
  return &kernels;
}

}  // namespace stereo::aggregation::cbca_internal

STEREO_IGNORE_GCC105593_END

#else

namespace stereo::aggregation::cbca_internal {
const LineKernels* Avx512LineKernels() { return nullptr; }
}  // namespace stereo::aggregation::cbca_internal

#endif
