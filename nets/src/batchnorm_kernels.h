// Per-channel loops of batch normalisation. One channel's values are `outer` contiguous blocks of
// `inner` elements, `stride` elements apart (N x C x spatial: outer = N, stride = C * spatial).
//
// Statistics accumulate in double around a shift (the channel's first value), so the variance
// keeps its digits when the mean is large: var = E[(x-k)^2] - E[x-k]^2 with k close to the mean.
// The elementwise passes compute in the tensor's type. float32 has AVX2 versions (same formulas,
// sums in a different but fixed order); each channel is one call on one thread, so results never
// depend on the thread count.
#pragma once

#include <cstdint>

namespace stereo::nn::detail {

struct ChannelLayout {
  int64_t outer = 1, inner = 1, stride = 0;  // see the file comment
  bool stream = false;  // float32 outputs use streaming stores (the whole tensor exceeds the cache)
  int64_t count() const { return outer * inner; }
};

// mean and biased variance of one channel.
template <typename T>
void ChannelMoments(const T* x, const ChannelLayout& l, double* mean, double* var);
// y = (x - mean) * scale + shift. float32 subtracts the mean as two floats (hi + lo), so x - mean
// keeps its digits when the mean is large against the spread.
template <typename T>
void ChannelAffine(const T* x, T* y, const ChannelLayout& l, double mean, T scale, T shift);
// sum_g = sum of g, sum_gc = sum of g * (x - mean).
template <typename T>
void ChannelGradSums(const T* g, const T* x, const ChannelLayout& l, double mean, double* sum_g, double* sum_gc);
// gx = scale * (g - g_shift - (x - mean) * x_factor) (training); x == nullptr: gx = scale * g.
template <typename T>
void ChannelGradInput(const T* g, const T* x, T* gx, const ChannelLayout& l, double mean, T scale, T g_shift,
                      T x_factor);

}  // namespace stereo::nn::detail
