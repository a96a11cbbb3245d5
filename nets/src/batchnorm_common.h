// Private to batchnorm_kernels.cc and batchnorm_kernels_avx2.cc: the pieces both forms share,
// so that the AVX2 form's heads, tails and finishing steps are the generic form's own code.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "batchnorm_kernels.h"

namespace stereo::nn::detail {

// Means from shifted sums: E[x] = k + E[x-k], Var = E[(x-k)^2] - E[x-k]^2, the last as one
// fused multiply-add (what GCC made of it in the native build; explicit, so that neither a
// build's tuning nor -ffp-contract decides).
inline void FinishMoments(double shift, double s1, double s2, int64_t count, double* mean, double* var) {
  const double c = static_cast<double>(count);
  const double m1 = s1 / c;
  *mean = shift + m1;
  *var = std::max(std::fma(-m1, m1, s2 / c), 0.0);
}

// mean = hi + lo in T (lo = 0 for double); (x - hi) is exact for x near the mean.
template <typename T>
struct SplitMean {
  T hi, lo;
  explicit SplitMean(double mean) : hi(static_cast<T>(mean)), lo(static_cast<T>(mean - static_cast<double>(hi))) {}
  T Centre(T x) const { return (x - hi) - lo; }
};

// Whether the float32 channel loops run their AVX2 forms (batchnorm_kernels_avx2.cc):
// ActiveSimd() is avx2 or wider (the CPU has AVX2 + FMA and STEREO_SIMD is not "scalar"). A build
// without x86 SIMD paths never does. Throws InvalidArgument for an invalid STEREO_SIMD.
bool UseBatchNormAvx2();

// The AVX2 forms of ChannelMoments / ChannelAffine / ChannelGradSums / ChannelGradInput for
// float32 (batchnorm_kernels.h); call only where UseBatchNormAvx2().
void ChannelMomentsAvx2(const float* x, const ChannelLayout& l, double* mean, double* var);
void ChannelAffineAvx2(const float* x, float* y, const ChannelLayout& l, double mean, float scale, float shift);
void ChannelGradSumsAvx2(const float* g, const float* x, const ChannelLayout& l, double mean, double* sum_g,
                         double* sum_gc);
void ChannelGradInputAvx2(const float* g, const float* x, float* gx, const ChannelLayout& l, double mean,
                          float scale, float g_shift, float x_factor);

}  // namespace stereo::nn::detail
