// The AVX2 form of the AD-Census integral-image row (adcensus_row.h), chosen at run time where
// ActiveSimd() is avx2 (it was inline code under #if __AVX2__ in adcensus_cost.cc before, so a
// portable build never ran it and a native one ran it under STEREO_SIMD=scalar too). Eight
// disparities at a time: the AD sums in int32 lanes and both terms from their tables (gathers),
// added as the scalar form adds them, so the same bits; the Hamming distances stay scalar
// popcounts. The tail runs CellCost, the scalar form.
#include "adcensus_row.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cstddef>
#include <cstdint>

namespace stereo::costs::adcensus_internal {
namespace {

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
    uint64_t ld[Words];
    for (int w = 0; w < Words; ++w) ld[w] = ldesc[w * width + x];
    __m256i lv8[C];
    for (int c = 0; c < C; ++c) lv8[c] = _mm256_set1_epi32(lv[c]);
    for (; k + 8 <= ke; k += 8) {
      const int j = base + k;
      __m256i sum = _mm256_setzero_si256();
      for (int c = 0; c < C; ++c) {
        const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rrev + c * width + j));
        sum = _mm256_add_epi32(sum, _mm256_abs_epi32(_mm256_sub_epi32(lv8[c], r)));
      }
      alignas(32) int32_t hamming[8];
      for (int i = 0; i < 8; ++i) {
        int h = 0;
        for (int w = 0; w < Words; ++w) h += __builtin_popcountll(ld[w] ^ rdesc[w * width + j + i]);
        hamming[i] = h;
      }
      const __m256 ad = _mm256_i32gather_ps(ad_term, sum, 4);
      const __m256 census = _mm256_i32gather_ps(
          census_term, _mm256_load_si256(reinterpret_cast<const __m256i*>(hamming)), 4);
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
