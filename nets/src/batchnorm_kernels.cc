// Batch-norm channel loops: generic versions (float64, and float32 without AVX2) and AVX2 float32
// versions that accumulate in double lanes. See batchnorm_kernels.h.
#include "batchnorm_kernels.h"

#include <algorithm>
#include <cmath>

#include "streaming_store.h"

namespace stereo::nn::detail {
namespace {

// Means from shifted sums: E[x] = k + E[x-k], Var = E[(x-k)^2] - E[x-k]^2.
void FinishMoments(double shift, double s1, double s2, int64_t count, double* mean, double* var) {
  const double c = static_cast<double>(count);
  const double m1 = s1 / c;
  *mean = shift + m1;
  *var = std::max(s2 / c - m1 * m1, 0.0);
}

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

// mean = hi + lo in T (lo = 0 for double); (x - hi) is exact for x near the mean.
template <typename T>
struct SplitMean {
  T hi, lo;
  explicit SplitMean(double mean) : hi(static_cast<T>(mean)), lo(static_cast<T>(mean - static_cast<double>(hi))) {}
  T Centre(T x) const { return (x - hi) - lo; }
};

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

#if defined(__AVX2__) && defined(__FMA__)
// The 8 floats at p as two vectors of 4 doubles.
inline void Widen(const float* p, __m256d* lo, __m256d* hi) {
  const __m256 v = _mm256_loadu_ps(p);
  *lo = _mm256_cvtps_pd(_mm256_castps256_ps128(v));
  *hi = _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1));
}

inline double HorizontalSum(__m256d a, __m256d b) {
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, _mm256_add_pd(a, b));
  return (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
}

#endif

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

#if defined(__AVX2__) && defined(__FMA__)
template <>
void ChannelMoments<float>(const float* x, const ChannelLayout& l, double* mean, double* var) {
  const double k = x[0];
  const __m256d vk = _mm256_set1_pd(k);
  __m256d s1a = _mm256_setzero_pd(), s1b = s1a, s2a = s1a, s2b = s1a;
  double t1 = 0.0, t2 = 0.0;
  for (int64_t n = 0; n < l.outer; ++n) {
    const float* p = x + n * l.stride;
    int64_t i = 0;
    for (; i + 8 <= l.inner; i += 8) {
      __m256d lo, hi;
      Widen(p + i, &lo, &hi);
      lo = _mm256_sub_pd(lo, vk);
      hi = _mm256_sub_pd(hi, vk);
      s1a = _mm256_add_pd(s1a, lo);
      s1b = _mm256_add_pd(s1b, hi);
      s2a = _mm256_fmadd_pd(lo, lo, s2a);
      s2b = _mm256_fmadd_pd(hi, hi, s2b);
    }
    for (; i < l.inner; ++i) {
      const double d = static_cast<double>(p[i]) - k;
      t1 += d;
      t2 += d * d;
    }
  }
  FinishMoments(k, HorizontalSum(s1a, s1b) + t1, HorizontalSum(s2a, s2b) + t2, l.count(), mean, var);
}

template <>
void ChannelAffine<float>(const float* x, float* y, const ChannelLayout& l, double mean, float scale, float shift) {
  const SplitMean<float> m(mean);
  const __m256 vhi = _mm256_set1_ps(m.hi), vlo = _mm256_set1_ps(m.lo), vs = _mm256_set1_ps(scale),
               vb = _mm256_set1_ps(shift);
  for (int64_t n = 0; n < l.outer; ++n) {
    const float* p = x + n * l.stride;
    MapFloats(
        y + n * l.stride, l.inner, l.stream,
        [&](int64_t i) {
          const __m256 centred = _mm256_sub_ps(_mm256_sub_ps(_mm256_loadu_ps(p + i), vhi), vlo);
          return _mm256_fmadd_ps(centred, vs, vb);
        },
        [&](int64_t i) { return std::fma(m.Centre(p[i]), scale, shift); });
  }
}

template <>
void ChannelGradSums<float>(const float* g, const float* x, const ChannelLayout& l, double mean, double* sum_g,
                            double* sum_gc) {
  const __m256d vm = _mm256_set1_pd(mean);
  __m256d sga = _mm256_setzero_pd(), sgb = sga, sca = sga, scb = sga;
  double tg = 0.0, tc = 0.0;
  for (int64_t n = 0; n < l.outer; ++n) {
    const float* pg = g + n * l.stride;
    const float* px = x + n * l.stride;
    int64_t i = 0;
    for (; i + 8 <= l.inner; i += 8) {
      __m256d glo, ghi, xlo, xhi;
      Widen(pg + i, &glo, &ghi);
      Widen(px + i, &xlo, &xhi);
      sga = _mm256_add_pd(sga, glo);
      sgb = _mm256_add_pd(sgb, ghi);
      sca = _mm256_fmadd_pd(glo, _mm256_sub_pd(xlo, vm), sca);
      scb = _mm256_fmadd_pd(ghi, _mm256_sub_pd(xhi, vm), scb);
    }
    for (; i < l.inner; ++i) {
      tg += static_cast<double>(pg[i]);
      tc += static_cast<double>(pg[i]) * (static_cast<double>(px[i]) - mean);
    }
  }
  *sum_g = HorizontalSum(sga, sgb) + tg;
  *sum_gc = HorizontalSum(sca, scb) + tc;
}

template <>
void ChannelGradInput<float>(const float* g, const float* x, float* gx, const ChannelLayout& l, double mean,
                             float scale, float g_shift, float x_factor) {
  const SplitMean<float> m(mean);
  const __m256 vhi = _mm256_set1_ps(m.hi), vlo = _mm256_set1_ps(m.lo), vs = _mm256_set1_ps(scale),
               vg = _mm256_set1_ps(g_shift), vf = _mm256_set1_ps(x_factor);
  for (int64_t n = 0; n < l.outer; ++n) {
    const float* pg = g + n * l.stride;
    float* o = gx + n * l.stride;
    if (x == nullptr) {
      MapFloats(o, l.inner, l.stream, [&](int64_t i) { return _mm256_mul_ps(vs, _mm256_loadu_ps(pg + i)); },
               [&](int64_t i) { return scale * pg[i]; });
      continue;
    }
    const float* px = x + n * l.stride;
    MapFloats(
        o, l.inner, l.stream,
        [&](int64_t i) {
          const __m256 centred = _mm256_sub_ps(_mm256_sub_ps(_mm256_loadu_ps(px + i), vhi), vlo);
          const __m256 shifted = _mm256_sub_ps(_mm256_loadu_ps(pg + i), vg);
          return _mm256_mul_ps(vs, _mm256_fnmadd_ps(centred, vf, shifted));
        },
        [&](int64_t i) { return scale * std::fma(-m.Centre(px[i]), x_factor, pg[i] - g_shift); });
  }
}
#endif

template void ChannelMoments<double>(const double*, const ChannelLayout&, double*, double*);
template void ChannelAffine<double>(const double*, double*, const ChannelLayout&, double, double, double);
template void ChannelGradSums<double>(const double*, const double*, const ChannelLayout&, double, double*, double*);
template void ChannelGradInput<double>(const double*, const double*, double*, const ChannelLayout&, double, double,
                                       double, double);
#if !(defined(__AVX2__) && defined(__FMA__))
template void ChannelMoments<float>(const float*, const ChannelLayout&, double*, double*);
template void ChannelAffine<float>(const float*, float*, const ChannelLayout&, double, float, float);
template void ChannelGradSums<float>(const float*, const float*, const ChannelLayout&, double, double*, double*);
template void ChannelGradInput<float>(const float*, const float*, float*, const ChannelLayout&, double, float, float,
                                      float);
#endif

}  // namespace stereo::nn::detail
