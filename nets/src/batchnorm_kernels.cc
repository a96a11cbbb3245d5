// Batch-norm channel loops: generic versions (float64, and float32 where UseBatchNormAvx2() is
// false) and the float32 dispatch to the AVX2 forms of batchnorm_kernels_avx2.cc, which
// accumulate in double lanes. See batchnorm_kernels.h.
#include "batchnorm_kernels.h"

#include <algorithm>
#include <cmath>

#include "batchnorm_common.h"

namespace stereo::nn::detail {
namespace {

template <typename T>
void MomentsGeneric(const T* x, const ChannelLayout& l, double* mean, double* var) {
  const double k = static_cast<double>(x[0]);
  double s1 = 0.0, s2 = 0.0;
  for (int64_t n = 0; n < l.outer; ++n) {
    const T* p = x + n * l.stride;
    for (int64_t i = 0; i < l.inner; ++i) {
      const double d = static_cast<double>(p[i]) - k;
      s1 += d;
      s2 += d * d;
    }
  }
  FinishMoments(k, s1, s2, l.count(), mean, var);
}

template <typename T>
void AffineGeneric(const T* x, T* y, const ChannelLayout& l, double mean, T scale, T shift) {
  const SplitMean<T> m(mean);
  for (int64_t n = 0; n < l.outer; ++n) {
    const T* p = x + n * l.stride;
    T* q = y + n * l.stride;
    for (int64_t i = 0; i < l.inner; ++i) q[i] = std::fma(m.Centre(p[i]), scale, shift);
  }
}

template <typename T>
void GradSumsGeneric(const T* g, const T* x, const ChannelLayout& l, double mean, double* sum_g, double* sum_gc) {
  double sg = 0.0, sc = 0.0;
  for (int64_t n = 0; n < l.outer; ++n) {
    const T* pg = g + n * l.stride;
    const T* px = x + n * l.stride;
    for (int64_t i = 0; i < l.inner; ++i) {
      sg += static_cast<double>(pg[i]);
      sc += static_cast<double>(pg[i]) * (static_cast<double>(px[i]) - mean);
    }
  }
  *sum_g = sg;
  *sum_gc = sc;
}

template <typename T>
void GradInputGeneric(const T* g, const T* x, T* gx, const ChannelLayout& l, double mean, T scale, T g_shift,
                      T x_factor) {
  const SplitMean<T> m(mean);
  for (int64_t n = 0; n < l.outer; ++n) {
    const T* pg = g + n * l.stride;
    T* o = gx + n * l.stride;
    if (x == nullptr) {
      for (int64_t i = 0; i < l.inner; ++i) o[i] = scale * pg[i];
      continue;
    }
    const T* px = x + n * l.stride;
    for (int64_t i = 0; i < l.inner; ++i) o[i] = scale * std::fma(-m.Centre(px[i]), x_factor, pg[i] - g_shift);
  }
}

}  // namespace

template <typename T>
void ChannelMoments(const T* x, const ChannelLayout& l, double* mean, double* var) {
  MomentsGeneric(x, l, mean, var);
}
template <typename T>
void ChannelAffine(const T* x, T* y, const ChannelLayout& l, double mean, T scale, T shift) {
  AffineGeneric(x, y, l, mean, scale, shift);
}
template <typename T>
void ChannelGradSums(const T* g, const T* x, const ChannelLayout& l, double mean, double* sum_g, double* sum_gc) {
  GradSumsGeneric(g, x, l, mean, sum_g, sum_gc);
}
template <typename T>
void ChannelGradInput(const T* g, const T* x, T* gx, const ChannelLayout& l, double mean, T scale, T g_shift,
                      T x_factor) {
  GradInputGeneric(g, x, gx, l, mean, scale, g_shift, x_factor);
}

template <>
void ChannelMoments<float>(const float* x, const ChannelLayout& l, double* mean, double* var) {
  if (UseBatchNormAvx2()) return ChannelMomentsAvx2(x, l, mean, var);
  MomentsGeneric(x, l, mean, var);
}
template <>
void ChannelAffine<float>(const float* x, float* y, const ChannelLayout& l, double mean, float scale, float shift) {
  if (UseBatchNormAvx2()) return ChannelAffineAvx2(x, y, l, mean, scale, shift);
  AffineGeneric(x, y, l, mean, scale, shift);
}
template <>
void ChannelGradSums<float>(const float* g, const float* x, const ChannelLayout& l, double mean, double* sum_g,
                            double* sum_gc) {
  if (UseBatchNormAvx2()) return ChannelGradSumsAvx2(g, x, l, mean, sum_g, sum_gc);
  GradSumsGeneric(g, x, l, mean, sum_g, sum_gc);
}
template <>
void ChannelGradInput<float>(const float* g, const float* x, float* gx, const ChannelLayout& l, double mean,
                             float scale, float g_shift, float x_factor) {
  if (UseBatchNormAvx2()) return ChannelGradInputAvx2(g, x, gx, l, mean, scale, g_shift, x_factor);
  GradInputGeneric(g, x, gx, l, mean, scale, g_shift, x_factor);
}

template void ChannelMoments<double>(const double*, const ChannelLayout&, double*, double*);
template void ChannelAffine<double>(const double*, double*, const ChannelLayout&, double, double, double);
template void ChannelGradSums<double>(const double*, const double*, const ChannelLayout&, double, double*, double*);
template void ChannelGradInput<double>(const double*, const double*, double*, const ChannelLayout&, double, double,
                                       double, double);

}  // namespace stereo::nn::detail
