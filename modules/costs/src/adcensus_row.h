// Private to adcensus_cost.cc: one row of the integral-image path of the AD-Census cost. lrow[c][x]
// holds the left intensities as ints, rrev[c][j] the right row reversed (j = W - 1 - x_r), ldesc
// and rdesc (reversed) the Census words; out_row receives the row's W x D costs, ad_term[sum] +
// census_term[hamming] per computable cell, `worst` elsewhere.
#pragma once

#include <cstdint>
#include <cstdlib>

#include "stereo/support/cost_common.h"

namespace stereo::costs::adcensus_internal {

// Left pixel x of a row: its computable disparity indices [*kb, *ke), the costs outside them set
// to `worst`; returns the reversed right-row index of disparity index 0 (index k reads base + k).
inline int PreparePixel(int x, int width, int min_disparity, int num_disparities, float worst,
                        float* out, int* kb, int* ke) {
  support::ValidIndexRange(x, width, min_disparity, num_disparities, kb, ke);
  support::FillOutside(out, *kb, *ke, num_disparities, worst);
  return width - 1 - x + min_disparity;
}

// The cost of left pixel x against reversed right index j, one disparity at a time (the tails of
// the vector forms use it too): integer AD sum and Hamming distance, then both table terms.
template <int C, int Words>
inline float CellCost(int width, int x, int j, const int32_t* lrow, const int32_t* rrev,
                      const uint64_t* ldesc, const uint64_t* rdesc, const float* ad_term,
                      const float* census_term) {
  int sum = 0;
  for (int c = 0; c < C; ++c) sum += std::abs(lrow[c * width + x] - rrev[c * width + j]);
  int hamming = 0;
  for (int w = 0; w < Words; ++w) hamming += __builtin_popcountll(ldesc[w * width + x] ^ rdesc[w * width + j]);
  return ad_term[sum] + census_term[hamming];
}

using IntegralRowFn = void (*)(int width, int min_disparity, int num_disparities,
                               const int32_t* lrow, const int32_t* rrev, const uint64_t* ldesc,
                               const uint64_t* rdesc, const float* ad_term,
                               const float* census_term, float worst, float* out_row);

// census_term holds at least this many entries (padded past the descriptor's bits), so that a
// vector form may load its first 64 whole.
constexpr int kCensusTableEntries = 64;

// The AVX-512 form for 1 or 3 channels and 1 or 2 descriptor words (same bits as the scalar and
// AVX2 forms); null when the build has no x86 SIMD paths. Call only when ActiveSimd() is avx512.
IntegralRowFn IntegralRowAvx512(int channels, int words, int census_bits);
// The AVX2 form (adcensus_row_avx2.cc) for 1 or 3 channels and 1 or 2 descriptor words; null
// when the build has no x86 SIMD paths. Call only when ActiveSimd() >= avx2.
IntegralRowFn IntegralRowAvx2(int channels, int words);

// Whether every one of the n values is a whole number in [0, 255] (IsIntegral in
// adcensus_cost.cc, one row at a time), 16 values per step; false for NaN. Call only when
// ActiveSimd() is avx512 (without x86 SIMD paths: the scalar test).
bool WholeNumbersAvx512(const float* values, int n);

}  // namespace stereo::costs::adcensus_internal
