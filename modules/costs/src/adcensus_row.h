// Private to adcensus_cost.cc: one row of the integral-image path of the AD-Census cost. lrow[c][x]
// holds the left intensities as ints, rrev[c][j] the right row reversed (j = W - 1 - x_r), ldesc
// and rdesc (reversed) the Census words; out_row receives the row's W x D costs, ad_term[sum] +
// census_term[hamming] per computable cell, `worst` elsewhere.
#pragma once

#include <cstdint>

namespace stereo::costs::adcensus_internal {

using IntegralRowFn = void (*)(int width, int min_disparity, int num_disparities,
                               const int32_t* lrow, const int32_t* rrev, const uint64_t* ldesc,
                               const uint64_t* rdesc, const float* ad_term,
                               const float* census_term, float worst, float* out_row);

// The AVX-512 form for 1 or 3 channels and 1 or 2 descriptor words (same bits as the scalar and
// AVX2 forms); null when the build has no x86 SIMD paths. Call only when ActiveSimd() is avx512.
IntegralRowFn IntegralRowAvx512(int channels, int words);

}  // namespace stereo::costs::adcensus_internal
