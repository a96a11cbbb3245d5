// The AVX-512 form of the AD-Census integral-image row (adcensus_row.h): 16 disparities per
// step, the Hamming distances by VPOPCNTQ instead of one scalar popcount per disparity; both
// terms come from the same tables and are added as the scalar loop adds them, so the same bits.
#include "adcensus_row.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::costs::adcensus_internal {
namespace {

// census_term[h] for 16 Hamming distances h < 64 from the table's first 64 entries held in
// four registers: two 32-entry permutes and a select on bit 5 instead of a gather (the same
// table entries, so the same bits).
STEREO_TARGET_AVX512 inline __m512 Lookup64(__m512i h, const __m512 (&t)[4]) {
  const __m512 lo = _mm512_permutex2var_ps(t[0], h, t[1]);
  const __m512 hi = _mm512_permutex2var_ps(t[2], h, t[3]);
  return _mm512_mask_blend_ps(_mm512_test_epi32_mask(h, _mm512_set1_epi32(32)), lo, hi);
}

// PermuteCensus: Words == 1 and fewer than 64 descriptor bits, the table padded to 64 entries.
template <int C, int Words, bool PermuteCensus>
STEREO_TARGET_AVX512 void Row(int width, int min_disparity, int num_disparities,
                              const int32_t* lrow, const int32_t* rrev, const uint64_t* ldesc,
                              const uint64_t* rdesc, const float* ad_term,
                              const float* census_term, float worst, float* out_row) {
  __m512 table[4];
  if (PermuteCensus) {
    for (int i = 0; i < 4; ++i) table[i] = _mm512_loadu_ps(census_term + 16 * i);
  }
  for (int x = 0; x < width; ++x) {
    float* out = out_row + static_cast<size_t>(x) * num_disparities;
    int kb, ke;
    const int base = PreparePixel(x, width, min_disparity, num_disparities, worst, out, &kb, &ke);
    __m512i lv[C];
    for (int c = 0; c < C; ++c) lv[c] = _mm512_set1_epi32(lrow[c * width + x]);
    __m512i ld[Words];
    for (int w = 0; w < Words; ++w) ld[w] = _mm512_set1_epi64(static_cast<long long>(ldesc[w * width + x]));
    int k = kb;
    for (; k + 16 <= ke; k += 16) {
      const int j = base + k;
      __m512i sum = _mm512_setzero_si512();
      for (int c = 0; c < C; ++c) {
        const __m512i r = _mm512_loadu_si512(rrev + c * width + j);
        sum = _mm512_add_epi32(sum, _mm512_abs_epi32(_mm512_sub_epi32(lv[c], r)));
      }
      __m512i h0 = _mm512_setzero_si512(), h1 = _mm512_setzero_si512();
      for (int w = 0; w < Words; ++w) {
        const uint64_t* rd = rdesc + w * width + j;
        h0 = _mm512_add_epi64(h0, _mm512_popcnt_epi64(_mm512_xor_si512(ld[w], _mm512_loadu_si512(rd))));
        h1 = _mm512_add_epi64(h1, _mm512_popcnt_epi64(_mm512_xor_si512(ld[w], _mm512_loadu_si512(rd + 8))));
      }
      const __m512i hamming = _mm512_inserti64x4(_mm512_castsi256_si512(_mm512_cvtepi64_epi32(h0)),
                                                 _mm512_cvtepi64_epi32(h1), 1);
      const __m512 ad = _mm512_i32gather_ps(sum, ad_term, 4);
      const __m512 census = PermuteCensus ? Lookup64(hamming, table) : _mm512_i32gather_ps(hamming, census_term, 4);
      _mm512_storeu_ps(out + k, _mm512_add_ps(ad, census));
    }
    for (; k < ke; ++k) {
      out[k] = CellCost<C, Words>(width, x, base + k, lrow, rrev, ldesc, rdesc, ad_term, census_term);
    }
  }
}

}  // namespace

STEREO_TARGET_AVX512 bool WholeNumbersAvx512(const float* values, int n) {
  for (int i = 0; i < n; i += 16) {
    const __mmask16 lanes = simd::FirstLanes16(n - i);
    const __m512 v = _mm512_maskz_loadu_ps(lanes, values + i);
    // Ordered compares: a NaN fails them all, as it fails the scalar test v == floor(v).
    const __mmask16 whole = _mm512_cmp_ps_mask(v, _mm512_roundscale_ps(v, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC), _CMP_EQ_OQ) &
                            _mm512_cmp_ps_mask(v, _mm512_setzero_ps(), _CMP_GE_OQ) &
                            _mm512_cmp_ps_mask(v, _mm512_set1_ps(255.0f), _CMP_LE_OQ);
    if ((whole & lanes) != lanes) return false;
  }
  return true;
}

IntegralRowFn IntegralRowAvx512(int channels, int words, int census_bits) {
  if (words == 1 && census_bits < kCensusTableEntries) {
    return channels == 1 ? Row<1, 1, true> : Row<3, 1, true>;
  }
  if (channels == 1) return words == 1 ? Row<1, 1, false> : Row<1, 2, false>;
  return words == 1 ? Row<3, 1, false> : Row<3, 2, false>;
}

}  // namespace stereo::costs::adcensus_internal

STEREO_IGNORE_GCC105593_END

#else

#include <cmath>

namespace stereo::costs::adcensus_internal {
IntegralRowFn IntegralRowAvx512(int, int, int) { return nullptr; }
bool WholeNumbersAvx512(const float* values, int n) {
  for (int i = 0; i < n; ++i) {
    if (values[i] != std::floor(values[i]) || values[i] < 0.0f || values[i] > 255.0f) return false;
  }
  return true;
}
}  // namespace stereo::costs::adcensus_internal

#endif
