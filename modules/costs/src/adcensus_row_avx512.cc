// The AVX-512 form of the AD-Census integral-image row (adcensus_row.h): 16 disparities per
// step, the Hamming distances by VPOPCNTQ instead of one scalar popcount per disparity, the AD
// term by byte permutes (VBMI) from the table's bytes; both terms come from the same tables and
// are added as the scalar loop adds them, so the same bits.
#include "adcensus_row.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <vector>

STEREO_IGNORE_GCC105593_BEGIN

// The AVX-512 target plus VBMI (byte permutes), which this file's Row checks for at run time.
#define STEREO_TARGET_AVX512_VBMI                                                                        \
  __attribute__((target("avx2,fma,bmi,bmi2,popcnt,avx512f,avx512bw,avx512dq,avx512vl,avx512vpopcntdq," \
                        "avx512vbmi")))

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
  const int32_t* planar;         // C == 1: rrev itself
  int width;
  RightRowOperands(int width, const int32_t* rrev, const uint64_t* rdesc)
      : packed(C == 3 ? width : 0), halves(static_cast<size_t>(2 * Words) * width), planar(rrev), width(width) {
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

// The AD table split into its floats' four bytes (plane b = bits [8b, 8b + 8) of every entry), so
// that VPERMI2B looks up 64 entries per instruction from 128-entry halves of a plane: a 3-channel
// sum takes 766 values, where a float lookup (32 entries per permute) needed a gather for every
// block holding a sum >= 256 (a fifth of the blocks of a KITTI pair). Lookups of the same
// entries, so the same floats. Entries past the table (766, 767) are 0 and never selected.
constexpr int kAdPlaneEntries = 768;
struct AdPlanes {
  alignas(64) uint8_t bytes[4][kAdPlaneEntries];
};

// Built per row (the row function's only view of the table): 16 entries per step.
STEREO_TARGET_AVX512 inline void BuildAdPlanes(const float* ad_term, int entries, AdPlanes* planes) {
  for (int e = 0; e < kAdPlaneEntries; e += 16) {
    const __m512i v = _mm512_castps_si512(_mm512_maskz_loadu_ps(simd::FirstLanes16(entries - e), ad_term + e));
    #pragma GCC unroll 4
    for (int b = 0; b < 4; ++b) {
      const __m128i bytes = _mm512_cvtepi32_epi8(_mm512_srli_epi32(v, 8 * b));
      _mm_store_si128(reinterpret_cast<__m128i*>(planes->bytes[b] + e), bytes);
    }
  }
}

// 64 bytes of one plane for the 64 indices i (bytes; entries base + (i & 255)) from the four
// registers t holding entries [base, base + 256) of that plane.
STEREO_TARGET_AVX512_VBMI inline __m512i PlaneLookup256(__m512i i, __mmask64 bit7, const __m512i* t) {
  return _mm512_mask_blend_epi8(bit7, _mm512_permutex2var_epi8(t[0], i, t[1]),
                                _mm512_permutex2var_epi8(t[2], i, t[3]));
}

// The AD terms of four blocks of 16 sums (s[0..3], each < kAdPlaneEntries) into ad[0..3]; low
// holds entries [0, 256) of each plane (low[4 * b + r]), the planes the rest. The sums are packed
// to bytes in the order of the saturating packs (per 128-bit lane: 4 of s[0], 4 of s[1], 4 of s[2],
// 4 of s[3]), which the byte and word unpacks that rebuild the floats undo, so each block's terms
// come back in its own lane order.
STEREO_TARGET_AVX512_VBMI inline void AdTerms64(const __m512i* s, const __m512i* low, const AdPlanes& planes,
                                                __m512* ad) {
  const __m512i words01 = _mm512_packus_epi32(s[0], s[1]), words23 = _mm512_packus_epi32(s[2], s[3]);
  const __m512i byte_mask = _mm512_set1_epi16(0xff);
  const __m512i index = _mm512_packus_epi16(_mm512_and_si512(words01, byte_mask), _mm512_and_si512(words23, byte_mask));
  const __mmask64 bit7 = _mm512_test_epi8_mask(index, _mm512_set1_epi8(static_cast<char>(0x80)));
  __m512i p[4];
  #pragma GCC unroll 4
  for (int b = 0; b < 4; ++b) p[b] = PlaneLookup256(index, bit7, low + 4 * b);
  // Sums >= 256 (three channels only): entries [256, 512) and [512, 768) by bits 8 and 9.
  const __m512i high = _mm512_packus_epi16(_mm512_srli_epi16(words01, 8), _mm512_srli_epi16(words23, 8));
  if (_mm512_test_epi8_mask(high, high) != 0) {
    #pragma GCC unroll 2
    for (int part = 1; part < 3; ++part) {
      const __mmask64 in_part = _mm512_cmpeq_epi8_mask(high, _mm512_set1_epi8(static_cast<char>(part)));
      if (in_part == 0) continue;
      #pragma GCC unroll 4
      for (int b = 0; b < 4; ++b) {
        const uint8_t* t = planes.bytes[b] + 256 * part;
        const __m512i r[4] = {_mm512_load_si512(t), _mm512_load_si512(t + 64), _mm512_load_si512(t + 128),
                              _mm512_load_si512(t + 192)};
        p[b] = _mm512_mask_blend_epi8(in_part, p[b], PlaneLookup256(index, bit7, r));
      }
    }
  }
  const __m512i lo01 = _mm512_unpacklo_epi8(p[0], p[1]), hi01 = _mm512_unpackhi_epi8(p[0], p[1]);
  const __m512i lo23 = _mm512_unpacklo_epi8(p[2], p[3]), hi23 = _mm512_unpackhi_epi8(p[2], p[3]);
  ad[0] = _mm512_castsi512_ps(_mm512_unpacklo_epi16(lo01, lo23));
  ad[1] = _mm512_castsi512_ps(_mm512_unpackhi_epi16(lo01, lo23));
  ad[2] = _mm512_castsi512_ps(_mm512_unpacklo_epi16(hi01, hi23));
  ad[3] = _mm512_castsi512_ps(_mm512_unpackhi_epi16(hi01, hi23));
}

// The AD sum and the census term of the 16 cells whose reversed right indices start at j (lv:
// the left pixel's packed or single intensity, ld its descriptor halves).
template <int C, int Words, bool PermuteCensus>
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline void Block(__m512i lv, const __m512i* ld,
                                                                      const RightRowOperands<C, Words>& right, int j,
                                                                      const __m512* table, const float* census_term,
                                                                      __m512i* sum, __m512* census) {
  if (C == 3) {
    // Byte weights of the packed AD sum: channel bytes 1, the empty top byte 0 (its difference
    // is 0 anyway); then pairs of 16-bit partial sums added into the 32-bit lane.
    const __m512i r = _mm512_loadu_si512(right.packed.data() + j);
    const __m512i diff = _mm512_sub_epi8(_mm512_max_epu8(lv, r), _mm512_min_epu8(lv, r));
    *sum = _mm512_madd_epi16(_mm512_maddubs_epi16(diff, _mm512_set1_epi32(0x00010101)), _mm512_set1_epi16(1));
  } else {
    *sum = _mm512_abs_epi32(_mm512_sub_epi32(lv, _mm512_loadu_si512(right.planar + j)));
  }
  __m512i hamming = _mm512_setzero_si512();
  for (int h = 0; h < 2 * Words; ++h) {
    const __m512i r = _mm512_loadu_si512(right.halves.data() + static_cast<size_t>(h) * right.width + j);
    hamming = _mm512_add_epi32(hamming, _mm512_popcnt_epi32(_mm512_xor_si512(ld[h], r)));
  }
  *census = PermuteCensus ? Lookup64(hamming, table) : _mm512_i32gather_ps(hamming, census_term, 4);
}

// PermuteCensus: Words == 1 and fewer than 64 descriptor bits, the table padded to 64 entries.
// Cells go in groups of four 16-lane blocks (the AD lookup's 64 bytes); a last group of one to
// three blocks looks up zero sums for the missing ones and stores only its own.
template <int C, int Words, bool PermuteCensus>
STEREO_TARGET_AVX512_VBMI void Row(int width, int min_disparity, int num_disparities,
                                   const int32_t* lrow, const int32_t* rrev, const uint64_t* ldesc,
                                   const uint64_t* rdesc, const float* ad_term,
                                   const float* census_term, float worst, float* out_row) {
  __m512 table[4];
  if (PermuteCensus) {
    for (int i = 0; i < 4; ++i) table[i] = _mm512_loadu_ps(census_term + 16 * i);
  }
  AdPlanes planes;
  BuildAdPlanes(ad_term, 255 * C + 1, &planes);
  __m512i low[16];
  for (int b = 0; b < 4; ++b) {
    for (int r = 0; r < 4; ++r) low[4 * b + r] = _mm512_load_si512(planes.bytes[b] + 64 * r);
  }
  const RightRowOperands<C, Words> right(width, rrev, rdesc);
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
    for (; k + 64 <= ke; k += 64) {
      __m512i sum[4];
      __m512 census[4], ad[4];
      #pragma GCC unroll 4
      for (int q = 0; q < 4; ++q) {
        Block<C, Words, PermuteCensus>(lv[0], ld, right, base + k + 16 * q, table, census_term, &sum[q], &census[q]);
      }
      AdTerms64(sum, low, planes, ad);
      #pragma GCC unroll 4
      for (int q = 0; q < 4; ++q) _mm512_storeu_ps(out + k + 16 * q, _mm512_add_ps(ad[q], census[q]));
    }
    if (k + 16 <= ke) {
      const int blocks = (ke - k) / 16;
      const __m512i zero = _mm512_setzero_si512();
      __m512i sum[4] = {zero, zero, zero, zero};
      __m512 census[4], ad[4];
      for (int q = 0; q < blocks; ++q) {
        Block<C, Words, PermuteCensus>(lv[0], ld, right, base + k + 16 * q, table, census_term, &sum[q], &census[q]);
      }
      AdTerms64(sum, low, planes, ad);
      for (int q = 0; q < blocks; ++q) _mm512_storeu_ps(out + k + 16 * q, _mm512_add_ps(ad[q], census[q]));
      k += 16 * blocks;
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
  // The AD lookup's byte permutes are AVX-512 VBMI (Ice Lake, Zen 4 and later, as VPOPCNTDQ);
  // without it (or with STEREO_NO_VBMI=1, stereo/base/simd.h) the AVX2 form runs.
  if (!UseAvx512Vbmi()) return nullptr;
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
