// The AVX2 form of the AD-Census integral-image row (adcensus_row.h), chosen at run time where
// ActiveSimd() is avx2 (it was inline code under #if __AVX2__ in adcensus_cost.cc before, so a
// portable build never ran it and a native one ran it under STEREO_SIMD=scalar too). Eight
// disparities at a time: the AD sums in int32 lanes and both terms from their tables (gathers),
// added as the scalar form adds them, so the same bits; the Hamming distances of four
// disparities per vector by a nibble table (AVX2 has no VPOPCNTQ; eight scalar POPCNTs stored
// and reloaded as a vector stalled on the store forwarding). The tail runs CellCost, the scalar
// form.
#include "adcensus_row.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cstddef>
#include <cstdint>

namespace stereo::costs::adcensus_internal {
namespace {

// Bits set in each 64-bit lane's bytes (nibble table), per byte: at most 8.
STEREO_TARGET_AVX2 __attribute__((always_inline)) inline __m256i ByteCounts(__m256i x) {
  const __m256i table = _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4,
                                         0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4);
  const __m256i nibble = _mm256_set1_epi8(0x0f);
  return _mm256_add_epi8(_mm256_shuffle_epi8(table, _mm256_and_si256(x, nibble)),
                         _mm256_shuffle_epi8(table, _mm256_and_si256(_mm256_srli_epi16(x, 4), nibble)));
}

// Hamming distances of the left words ld against reversed right indices j..j+3, one per 64-bit
// lane (the byte counts of all words summed, then added across each lane's bytes).
template <int Words>
STEREO_TARGET_AVX2 __attribute__((always_inline)) inline __m256i Hamming4(const __m256i* ld,
                                                                          const uint64_t* rdesc, int width,
                                                                          int j) {
  __m256i bytes = _mm256_setzero_si256();
  for (int w = 0; w < Words; ++w) {
    const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rdesc + w * width + j));
    bytes = _mm256_add_epi8(bytes, ByteCounts(_mm256_xor_si256(ld[w], r)));
  }
  return _mm256_sad_epu8(bytes, _mm256_setzero_si256());
}

template <int C, int Words>
STEREO_TARGET_AVX2 void Row(int width, int min_disparity, int num_disparities, const int32_t* lrow,
                            const int32_t* rrev, const uint64_t* ldesc, const uint64_t* rdesc,
                            const float* ad_term, const float* census_term, float worst, float* out_row) {
  for (int x = 0; x < width; ++x) {
    float* out = out_row + static_cast<size_t>(x) * num_disparities;
    int kb, ke;
    const int base = PreparePixel(x, width, min_disparity, num_disparities, worst, out, &kb, &ke);
    int k = kb;
    int lv[C];
    for (int c = 0; c < C; ++c) lv[c] = lrow[c * width + x];
    __m256i ld[Words];
    for (int w = 0; w < Words; ++w) ld[w] = _mm256_set1_epi64x(static_cast<long long>(ldesc[w * width + x]));
    __m256i lv8[C];
    for (int c = 0; c < C; ++c) lv8[c] = _mm256_set1_epi32(lv[c]);
    for (; k + 8 <= ke; k += 8) {
      const int j = base + k;
      __m256i sum = _mm256_setzero_si256();
      for (int c = 0; c < C; ++c) {
        const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rrev + c * width + j));
        sum = _mm256_add_epi32(sum, _mm256_abs_epi32(_mm256_sub_epi32(lv8[c], r)));
      }
      // The two halves' 64-bit distances as eight 32-bit lanes in disparity order: the shuffle
      // gives (j, j+1, j+4, j+5 | j+2, j+3, j+6, j+7), the permute puts the pairs in place.
      const __m256 lo = _mm256_castsi256_ps(Hamming4<Words>(ld, rdesc, width, j));
      const __m256 hi = _mm256_castsi256_ps(Hamming4<Words>(ld, rdesc, width, j + 4));
      const __m256i hamming = _mm256_permute4x64_epi64(
          _mm256_castps_si256(_mm256_shuffle_ps(lo, hi, _MM_SHUFFLE(2, 0, 2, 0))), _MM_SHUFFLE(3, 1, 2, 0));
      const __m256 ad = _mm256_i32gather_ps(ad_term, sum, 4);
      const __m256 census = _mm256_i32gather_ps(census_term, hamming, 4);
      _mm256_storeu_ps(out + k, _mm256_add_ps(ad, census));
    }
    for (; k < ke; ++k) {
      out[k] = CellCost<C, Words>(width, x, base + k, lrow, rrev, ldesc, rdesc, ad_term, census_term);
    }
  }
}

}  // namespace

IntegralRowFn IntegralRowAvx2(int channels, int words) {
  if (channels == 1) return words == 1 ? Row<1, 1> : Row<1, 2>;
  return words == 1 ? Row<3, 1> : Row<3, 2>;
}

}  // namespace stereo::costs::adcensus_internal

#else

namespace stereo::costs::adcensus_internal {
IntegralRowFn IntegralRowAvx2(int, int) { return nullptr; }
}  // namespace stereo::costs::adcensus_internal

#endif
