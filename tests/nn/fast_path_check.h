// Shared checks of the nn fast-path tests: random inputs, close-to comparisons, and running an
// op forward and backward in float32 and float64 at 1 and 2 threads.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn::fast_check {

using Inputs = std::vector<Tensor>;
using Op = std::function<Tensor(const Inputs&)>;

inline Tensor R(const Shape& shape, uint64_t seed, double lo = -1.0, double hi = 1.0, DType dtype = DType::kF64) {
  Rng rng(seed);
  return Tensor::Rand(shape, lo, hi, &rng, dtype);
}

// Index helpers for the naive references (row-major).
inline int64_t At4(const Shape& s, int64_t a, int64_t b, int64_t c, int64_t d) { return ((a * s[1] + b) * s[2] + c) * s[3] + d; }

inline void ExpectClose(const std::vector<double>& got, const std::vector<double>& want, double tol, const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  double worst = 0;
  size_t at = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double err = std::abs(got[i] - want[i]) / (1.0 + std::abs(want[i]));
    if (!(err <= worst)) worst = err, at = i;
  }
  EXPECT_LE(worst, tol) << what << ": element " << at << " is " << got[at] << ", expected " << want[at];
}

// Output and input gradients (for a fixed output gradient) of op on the inputs, in their dtype.
struct Pass {
  std::vector<double> out;
  std::vector<std::vector<double>> grads;
  std::vector<std::vector<unsigned char>> bytes;  // raw output + gradients, for bit comparisons
};

inline std::vector<unsigned char> Raw(const Tensor& t) {
  const auto* p = static_cast<const unsigned char*>(t.raw());
  return std::vector<unsigned char>(p, p + t.nbytes());
}

inline Pass Run(const Op& op, const Inputs& inputs, DType dtype) {
  Inputs leaves;
  for (const Tensor& t : inputs) leaves.push_back(t.To(dtype).Detach().Clone().set_requires_grad(true));
  Tensor y = op(leaves);
  Tensor probe = R(y.shape(), 99, -1, 1, dtype);
  Dot(y, probe).Backward();
  Pass p;
  p.out = y.ToDoubleVector();
  p.bytes.push_back(Raw(y));
  for (const Tensor& t : leaves) {
    p.grads.push_back(t.grad().ToDoubleVector());
    p.bytes.push_back(Raw(t.grad()));
  }
  return p;
}

// float32 vs float64 of the same op (outputs and gradients), and float32 1 vs 2 threads bit-exact.
inline void ExpectFastPathsAgree(const Op& op, const Inputs& inputs, double tol = 2e-5) {
  SetNumThreads(1);
  const Pass f64 = Run(op, inputs, DType::kF64);
  const Pass f32_one = Run(op, inputs, DType::kF32);
  SetNumThreads(2);
  const Pass f32_two = Run(op, inputs, DType::kF32);
  const Pass f64_two = Run(op, inputs, DType::kF64);
  ExpectClose(f32_one.out, f64.out, tol, "float32 output");
  for (size_t i = 0; i < f64.grads.size(); ++i) ExpectClose(f32_one.grads[i], f64.grads[i], tol, "float32 gradient");
  for (size_t i = 0; i < f32_one.bytes.size(); ++i) {
    EXPECT_TRUE(f32_one.bytes[i] == f32_two.bytes[i]) << "float32 tensor " << i << " differs for 1 vs 2 threads";
    EXPECT_TRUE(f64.bytes[i] == f64_two.bytes[i]) << "float64 tensor " << i << " differs for 1 vs 2 threads";
  }
}

inline void ExpectGrad(const Op& f, const Inputs& in, double tol = 1e-6) {
  SetNumThreads(1);
  Inputs leaves;
  for (const Tensor& t : in) leaves.push_back(t.Detach().Clone().set_requires_grad(true));
  GradCheckOptions o;
  o.abs_tolerance = tol;
  o.rel_tolerance = tol;
  const GradCheckResult r = CheckGradients(f, leaves, o);
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_GT(r.checked, 0);
}

}  // namespace stereo::nn::fast_check
