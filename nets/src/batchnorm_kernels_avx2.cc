// The AVX2 forms of the float32 batch-norm channel loops (batchnorm_kernels.h), chosen at run
// time (UseBatchNormAvx2) where they were #if __AVX2__ specialisations before, so a portable
// build never ran them and a native one ran them under STEREO_SIMD=scalar too. The statistics
// accumulate in double lanes (8 floats widened per step, the tail in scalar doubles): a fixed
// order, different from the generic form's; the elementwise passes give the generic form's
// bits (the same IEEE operations per element). No lambdas: a lambda does not inherit a
// function's target attribute, so every helper here carries STEREO_NN_TARGET_AVX2 itself.
#include "batchnorm_common.h"
#include "batchnorm_kernels.h"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "stereo/base/simd.h"

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

#define STEREO_NN_TARGET_AVX2 __attribute__((target("avx2,fma")))

namespace stereo::nn::detail {
namespace {

// The 8 floats at p as two vectors of 4 doubles.
STEREO_NN_TARGET_AVX2 __attribute__((always_inline)) inline void Widen(const float* p, __m256d* lo, __m256d* hi) {
  const __m256 v = _mm256_loadu_ps(p);
  *lo = _mm256_cvtps_pd(_mm256_castps256_ps128(v));
  *hi = _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1));
}

STEREO_NN_TARGET_AVX2 __attribute__((always_inline)) inline double HorizontalSum(__m256d a, __m256d b) {
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, _mm256_add_pd(a, b));
  return (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
}

// out[i] = op.Vec(i) for 8 lanes at a time, op.Scalar(i) elsewhere: streamed (8 lanes from the
// first 32-byte aligned element, then a fence, as streaming_store.h's MapStreamed) or with
// plain stores (as its MapFloats).
template <typename Op>
STEREO_NN_TARGET_AVX2 __attribute__((always_inline)) inline void Map(float* out, int64_t n, bool stream,
                                                                     const Op& op) {
  int64_t i = 0;
  if (stream) {
    while (i < n && (reinterpret_cast<uintptr_t>(out + i) & 31) != 0) {
      out[i] = op.Scalar(i);
      ++i;
    }
    for (; i + 8 <= n; i += 8) _mm256_stream_ps(out + i, op.Vec(i));
    for (; i < n; ++i) out[i] = op.Scalar(i);
    _mm_sfence();
    return;
  }
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(out + i, op.Vec(i));
  for (; i < n; ++i) out[i] = op.Scalar(i);
}

// y = (x - mean) * scale + shift.
struct AffineOp {
  const float* p;
  SplitMean<float> m;
  float scale, shift;
  __m256 vhi, vlo, vs, vb;
  STEREO_NN_TARGET_AVX2 __m256 Vec(int64_t i) const {
    const __m256 centred = _mm256_sub_ps(_mm256_sub_ps(_mm256_loadu_ps(p + i), vhi), vlo);
    return _mm256_fmadd_ps(centred, vs, vb);
  }
  STEREO_NN_TARGET_AVX2 float Scalar(int64_t i) const { return std::fma(m.Centre(p[i]), scale, shift); }
};

// gx = scale * g.
struct ScaleOp {
  const float* pg;
  float scale;
  __m256 vs;
  STEREO_NN_TARGET_AVX2 __m256 Vec(int64_t i) const { return _mm256_mul_ps(vs, _mm256_loadu_ps(pg + i)); }
  STEREO_NN_TARGET_AVX2 float Scalar(int64_t i) const { return scale * pg[i]; }
};

// gx = scale * (g - g_shift - (x - mean) * x_factor).
struct GradInputOp {
  const float* pg;
  const float* px;
  SplitMean<float> m;
  float scale, g_shift, x_factor;
  __m256 vhi, vlo, vs, vg, vf;
  STEREO_NN_TARGET_AVX2 __m256 Vec(int64_t i) const {
    const __m256 centred = _mm256_sub_ps(_mm256_sub_ps(_mm256_loadu_ps(px + i), vhi), vlo);
    const __m256 shifted = _mm256_sub_ps(_mm256_loadu_ps(pg + i), vg);
    return _mm256_mul_ps(vs, _mm256_fnmadd_ps(centred, vf, shifted));
  }
  STEREO_NN_TARGET_AVX2 float Scalar(int64_t i) const {
    return scale * std::fma(-m.Centre(px[i]), x_factor, pg[i] - g_shift);
  }
};

}  // namespace

// ActiveSimd() (stereo/base/simd.h) is the one reading of the CPU and of STEREO_SIMD: scalar
// switches these loops off as it does every SIMD path, and an invalid value throws here too.
bool UseBatchNormAvx2() { return ActiveSimd() >= SimdLevel::kAvx2; }

STEREO_NN_TARGET_AVX2 void ChannelMomentsAvx2(const float* x, const ChannelLayout& l, double* mean, double* var) {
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

STEREO_NN_TARGET_AVX2 void ChannelAffineAvx2(const float* x, float* y, const ChannelLayout& l, double mean,
                                             float scale, float shift) {
  const SplitMean<float> m(mean);
  AffineOp op{x, m, scale, shift, _mm256_set1_ps(m.hi), _mm256_set1_ps(m.lo), _mm256_set1_ps(scale),
              _mm256_set1_ps(shift)};
  for (int64_t n = 0; n < l.outer; ++n) {
    op.p = x + n * l.stride;
    Map(y + n * l.stride, l.inner, l.stream, op);
  }
}

STEREO_NN_TARGET_AVX2 void ChannelGradSumsAvx2(const float* g, const float* x, const ChannelLayout& l, double mean,
                                               double* sum_g, double* sum_gc) {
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

STEREO_NN_TARGET_AVX2 void ChannelGradInputAvx2(const float* g, const float* x, float* gx, const ChannelLayout& l,
                                                double mean, float scale, float g_shift, float x_factor) {
  const SplitMean<float> m(mean);
  for (int64_t n = 0; n < l.outer; ++n) {
    const float* pg = g + n * l.stride;
    float* o = gx + n * l.stride;
    if (x == nullptr) {
      Map(o, l.inner, l.stream, ScaleOp{pg, scale, _mm256_set1_ps(scale)});
      continue;
    }
    const GradInputOp op{pg, x + n * l.stride, m, scale, g_shift, x_factor, _mm256_set1_ps(m.hi),
                         _mm256_set1_ps(m.lo), _mm256_set1_ps(scale), _mm256_set1_ps(g_shift),
                         _mm256_set1_ps(x_factor)};
    Map(o, l.inner, l.stream, op);
  }
}

}  // namespace stereo::nn::detail

#else

namespace stereo::nn::detail {
bool UseBatchNormAvx2() { return false; }
void ChannelMomentsAvx2(const float*, const ChannelLayout&, double*, double*) { std::abort(); }
void ChannelAffineAvx2(const float*, float*, const ChannelLayout&, double, float, float) { std::abort(); }
void ChannelGradSumsAvx2(const float*, const float*, const ChannelLayout&, double, double*, double*) { std::abort(); }
void ChannelGradInputAvx2(const float*, const float*, float*, const ChannelLayout&, double, float, float, float) {
  std::abort();
}
}  // namespace stereo::nn::detail

#endif
