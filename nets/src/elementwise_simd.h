// AVX2 forms of the elementwise ops, for the float32 paths of ops_elementwise.cc: the four
// binary operations (each functor also has its scalar form) and the cheap activations. Each
// vector form computes, lane for lane, exactly what the op's scalar definition computes.
#pragma once

#include <cmath>

#include "simd_math.h"
#include "streaming_store.h"

namespace stereo::nn::detail {

// The four binary operations.
struct AddFn {
  template <typename T> T operator()(T x, T y) const { return x + y; }
#if defined(__AVX2__) && defined(__FMA__)
  __m256 operator()(__m256 x, __m256 y) const { return _mm256_add_ps(x, y); }
#endif
};
struct SubFn {
  template <typename T> T operator()(T x, T y) const { return x - y; }
#if defined(__AVX2__) && defined(__FMA__)
  __m256 operator()(__m256 x, __m256 y) const { return _mm256_sub_ps(x, y); }
#endif
};
struct MulFn {
  template <typename T> T operator()(T x, T y) const { return x * y; }
#if defined(__AVX2__) && defined(__FMA__)
  __m256 operator()(__m256 x, __m256 y) const { return _mm256_mul_ps(x, y); }
#endif
};
struct DivFn {
  template <typename T> T operator()(T x, T y) const { return x / y; }
#if defined(__AVX2__) && defined(__FMA__)
  __m256 operator()(__m256 x, __m256 y) const { return _mm256_div_ps(x, y); }
#endif
};

// An op without an AVX2 form: its float32 loops are the auto-vectorised scalar ones.
struct NoVector {};

// The cheap activations: vec(x) forward, vec(g, x, y) backward, lane for lane what the scalar
// lambdas in ops_elementwise.cc compute (including NaN and -0 inputs: max_ps returns its second
// operand, +0, for them, as `x > 0 ? x : 0` does).
#if defined(__AVX2__) && defined(__FMA__)
struct ReluVector {
  __m256 operator()(__m256 x) const { return _mm256_max_ps(x, _mm256_setzero_ps()); }
  // Backward from the output: y > 0 exactly where x > 0 (NaN inputs give y = 0 and no gradient).
  __m256 operator()(__m256 g, __m256, __m256 y) const {
    return _mm256_and_ps(_mm256_cmp_ps(y, _mm256_setzero_ps(), _CMP_GT_OQ), g);
  }
};
struct LeakyReluVector {
  __m256 slope;
  __m256 operator()(__m256 x) const {
    return _mm256_blendv_ps(_mm256_mul_ps(slope, x), x, _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_GT_OQ));
  }
  __m256 operator()(__m256 g, __m256 x, __m256) const {
    return _mm256_blendv_ps(_mm256_mul_ps(slope, g), g, _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_GT_OQ));
  }
};
struct AffineVector {  // AddScalar (x + shift) or MulScalar (x * scale)
  __m256 scale, shift;
  bool add;  // true: x + shift; false: x * scale
  __m256 operator()(__m256 x) const { return add ? _mm256_add_ps(x, shift) : _mm256_mul_ps(x, scale); }
  __m256 operator()(__m256 g, __m256, __m256) const { return add ? g : _mm256_mul_ps(g, scale); }
};
inline LeakyReluVector LeakyVec(double slope) { return {_mm256_set1_ps(static_cast<float>(slope))}; }
inline AffineVector AddVec(double s) { return {_mm256_setzero_ps(), _mm256_set1_ps(static_cast<float>(s)), true}; }
inline AffineVector MulVec(double s) { return {_mm256_set1_ps(static_cast<float>(s)), _mm256_setzero_ps(), false}; }
// Sigmoid through the vectorised exp of simd_math.h; the float32 scalar form in
// ops_elementwise.cc uses the matching ExpScalar, so every lane and tail gives the same value. NaN stays NaN.
struct SigmoidVector {
  __m256 operator()(__m256 x) const {
    const __m256 one = _mm256_set1_ps(1.0f);
    const __m256 e = Exp8(_mm256_or_ps(x, _mm256_set1_ps(-0.0f)));  // exp(-|x|)
    const __m256 inverse = _mm256_div_ps(one, _mm256_add_ps(one, e));  // one division: e/(1+e) = e * that
    const __m256 r = _mm256_blendv_ps(_mm256_mul_ps(e, inverse), inverse,
                                      _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_GE_OQ));
    return _mm256_blendv_ps(r, x, _mm256_cmp_ps(x, x, _CMP_UNORD_Q));
  }
  __m256 operator()(__m256 g, __m256, __m256 y) const {
    return _mm256_mul_ps(g, _mm256_mul_ps(y, _mm256_sub_ps(_mm256_set1_ps(1.0f), y)));
  }
};
#else
using ReluVector = NoVector;
using SigmoidVector = NoVector;
inline NoVector LeakyVec(double) { return {}; }
inline NoVector AddVec(double) { return {}; }
inline NoVector MulVec(double) { return {}; }
#endif

}  // namespace stereo::nn::detail
