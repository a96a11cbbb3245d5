// The fast paths of the elementwise ops, reductions and copies: broadcast arithmetic and unary
// ops in float32, sums over a dim and down to a broadcast shape, the reductions' broadcast-view
// gradients, streamed (non-temporal) outputs, parallel concat / narrow copies and the vector
// sigmoid, against naive references, float64 and 1 vs 2 threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <vector>

#include "fast_path_check.h"
#include "op_util.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/ops.h"
#include "tensor_impl.h"

namespace stereo::nn {
namespace {

using namespace fast_check;  // R, ExpectClose, ExpectFastPathsAgree, ExpectGrad, ...

// --- Elementwise with broadcasting --------------------------------------------------------------

// out[i] = f(a[bcast i], b[bcast i]) by explicit multi-index arithmetic.
std::vector<double> NaiveBroadcast(const Tensor& a, const Tensor& b, const std::function<double(double, double)>& f) {
  const Shape& sa = a.shape();
  const Shape& sb = b.shape();
  const size_t rank = std::max(sa.size(), sb.size());
  Shape os(rank), pa(rank, 1), pb(rank, 1);
  for (size_t i = 0; i < sa.size(); ++i) pa[rank - sa.size() + i] = sa[i];
  for (size_t i = 0; i < sb.size(); ++i) pb[rank - sb.size() + i] = sb[i];
  int64_t total = 1;
  for (size_t i = 0; i < rank; ++i) total *= (os[i] = std::max(pa[i], pb[i]));
  const std::vector<double> va = a.ToDoubleVector(), vb = b.ToDoubleVector();
  std::vector<double> out;
  for (int64_t flat = 0; flat < total; ++flat) {
    int64_t rem = flat, ia = 0, ib = 0, ma = 1, mb = 1;
    for (int d = static_cast<int>(rank) - 1; d >= 0; --d) {
      const int64_t idx = rem % os[d];
      rem /= os[d];
      ia += (pa[d] == 1 ? 0 : idx) * ma;
      ib += (pb[d] == 1 ? 0 : idx) * mb;
      ma *= pa[d];
      mb *= pb[d];
    }
    out.push_back(f(va[ia], vb[ib]));
  }
  return out;
}

TEST(OpsFast, BroadcastArithmeticMatchesNaive) {
  const std::vector<std::pair<Shape, Shape>> cases{
      {{2, 3, 5, 7, 9}, {1, 3, 1, 1, 1}},  // per-channel (a bias or BN scale)
      {{2, 3, 5, 7, 9}, {9}},              // last dim only
      {{3, 1, 5}, {2, 1, 4, 1}},           // both sides broadcast
      {{1}, {2, 3, 5}},                    // scalar-like first operand
      {{2, 3, 40, 50, 11}, {2, 3, 1, 1, 1}},  // several chunks
      {{4, 1, 1}, {4, 6, 1}},              // constant runs on both sides
  };
  for (const auto& [sa, sb] : cases) {
    const Tensor a = R(sa, 80), b = R(sb, 81, 0.5, 2.0);
    ExpectClose(Add(a, b).ToDoubleVector(), NaiveBroadcast(a, b, [](double x, double y) { return x + y; }), 0, "add");
    ExpectClose(Mul(a, b).ToDoubleVector(), NaiveBroadcast(a, b, [](double x, double y) { return x * y; }), 0, "mul");
    ExpectClose(Div(b, a).ToDoubleVector(), NaiveBroadcast(b, a, [](double x, double y) { return x / y; }), 0, "div");
    ExpectClose(Sub(a.To(DType::kF32), b.To(DType::kF32)).ToDoubleVector(),
                NaiveBroadcast(a, b, [](double x, double y) { return x - y; }), 1e-7, "sub f32");
    ExpectFastPathsAgree([](const Inputs& v) { return Mul(v[0], v[1]); }, {a, b}, 1e-5);
    ExpectFastPathsAgree([](const Inputs& v) { return Sub(v[0], v[1]); }, {a, b}, 1e-5);
  }
}

TEST(OpsFast, UnaryOpsInFloat32) {
  const Tensor x = R({2, 3, 40, 50, 11}, 90, -3, 3);
  const std::vector<double> v = x.ToDoubleVector();
  const std::vector<double> relu = Relu(x.To(DType::kF32)).ToDoubleVector();
  const std::vector<double> sig = Sigmoid(x.To(DType::kF32)).ToDoubleVector();
  for (size_t i = 0; i < v.size(); ++i) {
    ASSERT_EQ(relu[i], std::max(static_cast<double>(static_cast<float>(v[i])), 0.0));
    ASSERT_NEAR(sig[i], 1.0 / (1.0 + std::exp(-v[i])), 2e-7);
  }
  ExpectFastPathsAgree([](const Inputs& in) { return Relu(in[0]); }, {x});
  ExpectFastPathsAgree([](const Inputs& in) { return LeakyRelu(in[0], 0.2); }, {x});
  ExpectFastPathsAgree([](const Inputs& in) { return Sigmoid(in[0]); }, {x});
}

TEST(OpsFast, SumOverDimMatchesNaive) {
  // inner 300 (> one 256-column block), inner 1 (last dim), and a middle dim.
  const std::vector<std::pair<Shape, int>> cases{{{2, 7, 300}, 1}, {{3, 5, 37}, 2}, {{2, 3, 4, 5, 6}, 2}};
  for (const auto& [shape, dim] : cases) {
    const Tensor x = R(shape, 100);
    int64_t outer = 1, inner = 1;
    for (int i = 0; i < dim; ++i) outer *= shape[i];
    for (size_t i = dim + 1; i < shape.size(); ++i) inner *= shape[i];
    const std::vector<double> v = x.ToDoubleVector();
    std::vector<double> want(static_cast<size_t>(outer * inner), 0.0);
    for (int64_t o = 0; o < outer; ++o)
      for (int64_t k = 0; k < shape[dim]; ++k)
        for (int64_t i = 0; i < inner; ++i) want[o * inner + i] += v[(o * shape[dim] + k) * inner + i];
    ExpectClose(Sum(x, dim).ToDoubleVector(), want, 1e-15, "sum f64");
    ExpectClose(Sum(x.To(DType::kF32), dim).ToDoubleVector(), want, 1e-6, "sum f32");
    std::vector<double> mean = want;
    for (double& m : mean) m /= static_cast<double>(shape[dim]);
    ExpectClose(Mean(x, dim, true).ToDoubleVector(), mean, 1e-15, "mean f64");
    ExpectFastPathsAgree([dim = dim](const Inputs& in) { return Sum(in[0], dim); }, {x});
  }
  const Tensor big = R({3, 70001}, 101);
  double total = 0;
  for (double e : big.ToDoubleVector()) total += e;
  EXPECT_NEAR(Sum(big).item(), total, 1e-9);
  ExpectFastPathsAgree([](const Inputs& in) { return Sum(in[0]); }, {big});
}

// The reductions' backward rules return broadcast views: no full-size gradient is written until
// something other than a broadcasting op reads it (PyTorch returns an expand view as well).
TEST(OpsFast, ReductionBackwardReturnsABroadcastView) {
  Tensor x = R({2, 7, 3, 5}, 60, -1, 1, DType::kF32).set_requires_grad(true);
  Tensor g = R({2, 3, 5}, 61, -1, 1, DType::kF32);
  for (bool mean : {false, true}) {
    Tensor y = mean ? Mean(x, 1) : Sum(x, 1);
    const std::vector<Tensor> grads = y.impl()->grad_fn->backward(g);
    ASSERT_EQ(grads.size(), 1u);
    EXPECT_TRUE(grads[0].is_expanded());
    EXPECT_EQ(grads[0].shape(), x.shape());
    const std::vector<double> gv = g.ToDoubleVector();
    const std::vector<double> got = grads[0].ToDoubleVector();  // materialises
    const float scale = mean ? 1.0f / 7.0f : 1.0f;
    for (int64_t n = 0; n < 2; ++n)
      for (int64_t k = 0; k < 7; ++k)
        for (int64_t p = 0; p < 15; ++p) {
          const float want = static_cast<float>(gv[n * 15 + p]) * scale;
          ASSERT_EQ(got[(n * 7 + k) * 15 + p], static_cast<double>(want)) << n << " " << k << " " << p;
        }
  }
  Tensor total = Sum(x);
  const std::vector<Tensor> grads = total.impl()->grad_fn->backward(Tensor::Scalar(3.0));
  EXPECT_TRUE(grads[0].is_expanded());
  EXPECT_EQ(grads[0].Get(x.numel() - 1), 3.0);
  // The full pass still gives the leaf an ordinary gradient of the right values.
  Tensor loss = Sum(Mul(Sum(x, 1, true), g.Reshape({2, 1, 3, 5})));
  loss.Backward();
  EXPECT_FALSE(x.grad().is_expanded());
  EXPECT_EQ(x.grad().Get((1 * 7 + 4) * 15 + 9), g.Get(1 * 15 + 9));
}

// Outputs of 4 MiB or more are written with streaming stores through AVX2 forms of the ops; they
// must give exactly what the scalar definitions give, NaN, infinities and signed zeros included,
// also where broadcast runs start unaligned (odd run length).
TEST(OpsFast, StreamedElementwiseOutputsAreExact) {
  const int64_t len = (int64_t{1} << 20) / 3 + 37;  // 3 * len floats > 4 MiB, odd
  Rng rng(70);
  Tensor a = Tensor::Rand({1, 3, len}, -2, 2, &rng, DType::kF32);
  Tensor b = Tensor::Rand({1, 3, len}, 0.5, 2, &rng, DType::kF32);
  float* pa = a.data<float>();
  const float specials[] = {std::nanf(""), -0.0f, 0.0f, INFINITY, -INFINITY, 1e-40f, -1e-40f};
  for (int i = 0; i < 7; ++i) pa[i * 1001 + 3] = specials[i];
  const std::vector<double> av = a.ToDoubleVector(), bv = b.ToDoubleVector();
  auto expect_map = [&](const Tensor& got, const std::function<float(int64_t)>& want, const char* what) {
    ASSERT_EQ(got.numel(), a.numel()) << what;
    const float* g = got.data<float>();
    for (int64_t i = 0; i < got.numel(); ++i) {
      const float w = want(i);
      // Bitwise equality (NaN == NaN, -0 != +0).
      uint32_t gb, wb;
      std::memcpy(&gb, &g[i], 4);
      std::memcpy(&wb, &w, 4);
      ASSERT_EQ(gb, wb) << what << " at " << i << ": " << g[i] << " vs " << w;
    }
  };
  const auto x = [&](int64_t i) { return static_cast<float>(av[i]); };
  const auto y = [&](int64_t i) { return static_cast<float>(bv[i]); };
  expect_map(Relu(a), [&](int64_t i) { return x(i) > 0.f ? x(i) : 0.f; }, "relu");
  expect_map(LeakyRelu(a, 0.1), [&](int64_t i) { return x(i) > 0.f ? x(i) : 0.1f * x(i); }, "leaky_relu");
  expect_map(AddScalar(a, 0.3), [&](int64_t i) { return x(i) + 0.3f; }, "add_scalar");
  expect_map(MulScalar(a, -1.7), [&](int64_t i) { return x(i) * -1.7f; }, "mul_scalar");
  expect_map(Add(a, b), [&](int64_t i) { return x(i) + y(i); }, "add");
  expect_map(Sub(a, b), [&](int64_t i) { return x(i) - y(i); }, "sub");
  expect_map(Mul(a, b), [&](int64_t i) { return x(i) * y(i); }, "mul");
  expect_map(Div(a, b), [&](int64_t i) { return x(i) / y(i); }, "div");
  // Broadcast: a per-channel factor (constant runs) and a row repeated over channels.
  Tensor c = Tensor::FromVector(std::vector<float>{0.5f, -3.0f, 1.25f}, {1, 3, 1});
  expect_map(Mul(a, c), [&](int64_t i) { return x(i) * (i / len == 0 ? 0.5f : i / len == 1 ? -3.0f : 1.25f); }, "mul_bcast");
  Tensor row = b.Narrow(1, 1, 1);
  expect_map(Sub(row, a), [&](int64_t i) { return y(len + i % len) - x(i); }, "sub_bcast_row");
  // Backward rules (relu, leaky relu) from a fixed output gradient.
  Tensor leaf = a.Detach().set_requires_grad(true);
  for (double slope : {0.0, 0.2}) {
    Tensor out = slope == 0.0 ? Relu(leaf) : LeakyRelu(leaf, slope);
    const std::vector<Tensor> grads = out.impl()->grad_fn->backward(b);
    const float fs = static_cast<float>(slope);
    expect_map(grads[0], [&](int64_t i) { return x(i) > 0.f ? y(i) : (slope == 0.0 ? 0.f : fs * y(i)); },
               slope == 0.0 ? "relu_backward" : "leaky_relu_backward");
  }
}

// SumToShape (parallel: per-run totals, or run positions split across threads) against a naive
// double-precision reduction, bit-identical for 1 and 2 threads, and the fused product version
// bit-identical to SumToShape(Mul(...)).
TEST(OpsFast, SumToShapeMatchesNaiveAndIsThreadIndependent) {
  const std::vector<std::pair<Shape, Shape>> cases = {
      {{3, 5, 7001}, {5, 1}},     // reduce runs, one target each
      {{6, 2, 9001}, {2, 1}},     // reduce runs, six runs per target
      {{4, 3, 20001}, {3, 20001}},  // elementwise runs longer than a chunk
      {{7, 33, 5}, {7, 1, 5}},    // short elementwise runs
      {{2, 3, 5, 7}, {1, 1, 1}},  // everything into one element
      {{5, 1, 9}, {1, 9}}};
  for (const auto& [from, to] : cases) {
    for (DType dtype : {DType::kF32, DType::kF64}) {
      Tensor g = R(from, 80, -1, 1, dtype);
      Tensor h = R(from, 81, -1, 1, dtype);
      // Naive: every element added in double to its target.
      const std::vector<double> gv = g.ToDoubleVector();
      std::vector<double> want(static_cast<size_t>(ShapeNumel(to)), 0.0);
      const size_t off = from.size() - to.size();
      for (int64_t i = 0; i < g.numel(); ++i) {
        int64_t rem = i, target = 0, stride = 1;
        for (int d = static_cast<int>(from.size()) - 1; d >= 0; --d) {
          const int64_t index = rem % from[d];
          rem /= from[d];
          if (d >= static_cast<int>(off)) {
            if (to[d - off] != 1) target += index * stride;
            stride *= to[d - off];
          }
        }
        want[target] += gv[i];
      }
      SetNumThreads(1);
      const Tensor one = detail::SumToShape(g, to);
      const Tensor product_one = detail::SumProductToShape(g, h, to);
      SetNumThreads(2);
      const Tensor two = detail::SumToShape(g, to);
      const Tensor product_two = detail::SumProductToShape(g, h, to);
      const Tensor unfused = detail::SumToShape(Mul(g, h), to);
      ExpectClose(one.ToDoubleVector(), want, dtype == DType::kF32 ? 1e-6 : 1e-13, "SumToShape");
      EXPECT_EQ(one.ToDoubleVector(), two.ToDoubleVector()) << ShapeString(from) << " -> " << ShapeString(to);
      EXPECT_EQ(product_one.ToDoubleVector(), unfused.ToDoubleVector()) << ShapeString(from);
      EXPECT_EQ(product_two.ToDoubleVector(), unfused.ToDoubleVector()) << ShapeString(from);
    }
  }
}

// Concat and strided Narrow copy through parallel pieces (streamed above 4 MiB): against naive
// index arithmetic, on odd sizes whose ranges start unaligned, small and large, 1 and 2 threads.
TEST(OpsFast, ConcatAndNarrowCopiesAreExact) {
  for (int64_t w : {int64_t{5}, int64_t{20011}}) {  // 20011: the output exceeds 4 MiB
    Tensor a = R({3, 7, w}, 100, -1, 1, DType::kF32), b = R({3, 2, w}, 101, -1, 1, DType::kF32),
           c = R({3, 9, w}, 102, -1, 1, DType::kF32);
    const std::vector<double> av = a.ToDoubleVector(), bv = b.ToDoubleVector(), cv = c.ToDoubleVector();
    for (int threads : {1, 2}) {
      SetNumThreads(threads);
      const std::vector<double> got = Concat({a, b, c}, 1).ToDoubleVector();
      ASSERT_EQ(got.size(), static_cast<size_t>(3 * 18 * w));
      for (int64_t o = 0; o < 3; ++o)
        for (int64_t ch = 0; ch < 18; ++ch)
          for (int64_t i = 0; i < w; i += (w > 100 ? 97 : 1)) {
            const double want = ch < 7 ? av[(o * 7 + ch) * w + i]
                                : ch < 9 ? bv[(o * 2 + ch - 7) * w + i]
                                         : cv[(o * 9 + ch - 9) * w + i];
            ASSERT_EQ(got[(o * 18 + ch) * w + i], want) << o << " " << ch << " " << i;
          }
      const std::vector<double> narrow = c.Narrow(1, 3, 5).ToDoubleVector();
      for (int64_t o = 0; o < 3; ++o)
        for (int64_t ch = 0; ch < 5; ++ch)
          for (int64_t i = 0; i < w; i += (w > 100 ? 89 : 1)) {
            ASSERT_EQ(narrow[(o * 5 + ch) * w + i], cv[(o * 9 + ch + 3) * w + i]);
          }
    }
  }
}

// Sigmoid's float32 vector form (AVX2 exp) against double precision, NaN and infinities, and the
// same value for an element whatever lane or tail position it falls into.
TEST(OpsFast, SigmoidVectorFormIsAccurateAndPositionIndependent) {
  Tensor x = R({1, 1001}, 130, -30, 30, DType::kF32);
  float* px = x.data<float>();
  const float specials[] = {std::nanf(""), INFINITY, -INFINITY, 0.0f, -0.0f, 88.0f, -88.0f, -100.0f, 1e-30f};
  for (int i = 0; i < 9; ++i) px[i * 97 + 5] = specials[i];
  const std::vector<double> xv = x.ToDoubleVector();
  const std::vector<double> y = Sigmoid(x).ToDoubleVector();
  for (size_t i = 0; i < xv.size(); ++i) {
    if (std::isnan(xv[i])) {
      EXPECT_TRUE(std::isnan(y[i])) << i;
      continue;
    }
    const double want = 1.0 / (1.0 + std::exp(-xv[i]));
    EXPECT_NEAR(y[i], want, 1e-6 * want + 1e-37) << "x = " << xv[i];
  }
  for (int64_t shift : {1, 3, 7}) {
    const std::vector<double> shifted = Sigmoid(x.Narrow(1, shift, 1001 - shift)).ToDoubleVector();
    for (size_t i = 0; i < shifted.size(); ++i) {
      if (std::isnan(y[i + shift])) continue;
      ASSERT_EQ(shifted[i], y[i + shift]) << "shift " << shift << " at " << i;
    }
  }
  ExpectFastPathsAgree([](const Inputs& v) { return Sigmoid(v[0]); }, {R({3, 5, 77}, 131, -8, 8)});
}

}  // namespace
}  // namespace stereo::nn
