// The AVX-512 form of the AD-Census integral-image row (adcensus_row.h): 16 disparities per
// step, the Hamming distances by VPOPCNTQ instead of one scalar popcount per disparity; both
// terms come from the same tables and are added as the scalar loop adds them, so the same bits.
#include "adcensus_row.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <vector>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::costs::adcensus_internal {
namespace {

// census_term[h] for 16 Hamming distances h < 64 from the table's first 64 entries held in
// four registers: two 32-entry permutes and a select on bit 5 instead of a gather (the same
// table entries, so the same bits).
STEREO_TARGET_AVX512 inline __m512 Lookup64(__m512i h, const __m512* t) {
  const __m512 lo = _mm512_permutex2var_ps(t[0], h, t[1]);
  const __m512 hi = _mm512_permutex2var_ps(t[2], h, t[3]);
  return _mm512_mask_blend_ps(_mm512_test_epi32_mask(h, _mm512_set1_epi32(32)), lo, hi);
}

// The right row's operands for the 16-lane step, rebuilt once per row (O(width) against the
// row's O(width * D) cells): at 3 channels the intensities packed into the low three bytes of
// one word per pixel, so that the AD sum of 16 cells takes one load, a byte absolute difference
// and two multiply-adds instead of three loads and nine ops; the descriptor words split into
// 32-bit halves, so that the Hamming distances come out in 32-bit lanes with no narrowing
// shuffles. Both give the same integers as the planar form.
template <int C, int Words>
struct RightRowOperands {
  std::vector<uint32_t> packed;  // C == 3: rrev's three channels, byte c = channel c
  std::vector<uint32_t> halves;  // 2 * Words planes: plane 2w + b = bits [32b, 32b + 32) of word w
  RightRowOperands(int width, const int32_t* rrev, const uint64_t* rdesc)
      : packed(C == 3 ? width : 0), halves(static_cast<size_t>(2 * Words) * width) {
    if (C == 3) {
      for (int j = 0; j < width; ++j) {
        packed[j] = static_cast<uint32_t>(rrev[j]) | static_cast<uint32_t>(rrev[width + j]) << 8 |
                    static_cast<uint32_t>(rrev[2 * width + j]) << 16;
      }
    }
    for (int w = 0; w < Words; ++w) {
      for (int j = 0; j < width; ++j) {
        const uint64_t word = rdesc[w * width + j];
        halves[static_cast<size_t>(2 * w) * width + j] = static_cast<uint32_t>(word);
        halves[static_cast<size_t>(2 * w + 1) * width + j] = static_cast<uint32_t>(word >> 32);
      }
    }
  }
};

// The same for h < 128 from the first 128 entries in eight registers (selects on bits 5 and 6).
STEREO_TARGET_AVX512 inline __m512 Lookup128(__m512i h, const __m512* t) {
  const __m512 a = Lookup64(h, t);
  const __m512 b = Lookup64(h, t + 4);
  return _mm512_mask_blend_ps(_mm512_test_epi32_mask(h, _mm512_set1_epi32(64)), a, b);
}

// The same for h < 256 from the first 256 entries in sixteen registers (then bit 7).
STEREO_TARGET_AVX512 inline __m512 Lookup256(__m512i h, const __m512* t) {
  const __m512 a = Lookup128(h, t);
  const __m512 b = Lookup128(h, t + 8);
  return _mm512_mask_blend_ps(_mm512_test_epi32_mask(h, _mm512_set1_epi32(128)), a, b);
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
  __m512 ad_table[16];  // the AD table holds 255 * C + 1 >= 256 entries
  for (int i = 0; i < 16; ++i) ad_table[i] = _mm512_loadu_ps(ad_term + 16 * i);
  const RightRowOperands<C, Words> right(width, rrev, rdesc);
  // Byte weights of the packed AD sum: channel bytes 1, the empty top byte 0 (its difference
  // is 0 anyway); then pairs of 16-bit partial sums added into the 32-bit lane.
  const __m512i byte_ones = _mm512_set1_epi32(0x00010101);
  const __m512i word_ones = _mm512_set1_epi16(1);
  for (int x = 0; x < width; ++x) {
    float* out = out_row + static_cast<size_t>(x) * num_disparities;
    int kb, ke;
    const int base = PreparePixel(x, width, min_disparity, num_disparities, worst, out, &kb, &ke);
    __m512i lv[C];
    if (C == 3) {
      lv[0] = _mm512_set1_epi32(static_cast<int>(lrow[x] | lrow[width + x] << 8 | lrow[2 * width + x] << 16));
    } else {
      lv[0] = _mm512_set1_epi32(lrow[x]);
    }
    __m512i ld[2 * Words];
    for (int w = 0; w < Words; ++w) {
      ld[2 * w] = _mm512_set1_epi32(static_cast<int>(static_cast<uint32_t>(ldesc[w * width + x])));
      ld[2 * w + 1] = _mm512_set1_epi32(static_cast<int>(static_cast<uint32_t>(ldesc[w * width + x] >> 32)));
    }
    int k = kb;
    for (; k + 16 <= ke; k += 16) {
      const int j = base + k;
      __m512i sum;
      if (C == 3) {
        const __m512i r = _mm512_loadu_si512(right.packed.data() + j);
        const __m512i diff = _mm512_sub_epi8(_mm512_max_epu8(lv[0], r), _mm512_min_epu8(lv[0], r));
        sum = _mm512_madd_epi16(_mm512_maddubs_epi16(diff, byte_ones), word_ones);
      } else {
        sum = _mm512_abs_epi32(_mm512_sub_epi32(lv[0], _mm512_loadu_si512(rrev + j)));
      }
      __m512i hamming = _mm512_setzero_si512();
      for (int h = 0; h < 2 * Words; ++h) {
        const __m512i r = _mm512_loadu_si512(right.halves.data() + static_cast<size_t>(h) * width + j);
        hamming = _mm512_add_epi32(hamming, _mm512_popcnt_epi32(_mm512_xor_si512(ld[h], r)));
      }
      // Where all 16 sums are below 256 (most blocks of real pairs; always at 1 channel), the
      // table's first 256 entries from registers: eight permutes and seven blends cost less than
      // the gather, which stays for the rest.
      const __m512 ad = _mm512_cmpge_epu32_mask(sum, _mm512_set1_epi32(256)) == 0 ? Lookup256(sum, ad_table)
                                                                                   : _mm512_i32gather_ps(sum, ad_term, 4);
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
