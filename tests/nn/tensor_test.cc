#include <gtest/gtest.h>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {
namespace {

TEST(Tensor, CreationShapesAndDtypes) {
  Tensor t = Tensor::Zeros({2, 3, 4});
  EXPECT_EQ(t.numel(), 24);
  EXPECT_EQ(t.dim(), 3);
  EXPECT_EQ(t.size(-1), 4);
  EXPECT_EQ(t.dtype(), DType::kF32);
  EXPECT_EQ(Tensor::Full({2}, 2.5, DType::kF64).data<double>()[1], 2.5);
  EXPECT_THROW(t.data<double>(), InvalidArgument);
  EXPECT_THROW(Tensor::Zeros({1, 1, 1, 1, 1, 1}), InvalidArgument);
  EXPECT_THROW(Tensor::FromVector(std::vector<float>{1, 2, 3}, {2, 2}), InvalidArgument);
  EXPECT_EQ(Tensor::Scalar(3.0).item(), 3.0);
  EXPECT_THROW(t.item(), InvalidArgument);
}

TEST(Tensor, RngIsDeterministicAndPlatformIndependent) {
  Rng a(123), b(123);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(a.NextU64(), b.NextU64());
  // splitmix64 reference value for seed 0 (first output).
  Rng z(0);
  EXPECT_EQ(z.NextU64(), 0xE220A8397B1DCDAFull);
  Rng n(5);
  double mean = 0.0;
  for (int i = 0; i < 20000; ++i) mean += n.Normal();
  EXPECT_NEAR(mean / 20000, 0.0, 0.03);
}

TEST(Tensor, ReshapeAndNarrowShareStorageWhenContiguous) {
  Tensor t = Tensor::FromVector(std::vector<float>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}, {1, 3, 4});
  Tensor r = t.Reshape({3, -1});
  EXPECT_EQ(r.shape(), (Shape{3, 4}));
  EXPECT_EQ(r.storage_id(), t.storage_id());
  Tensor n = t.Narrow(1, 1, 2);  // dims before 1 have size 1: a view
  EXPECT_EQ(n.storage_id(), t.storage_id());
  EXPECT_EQ(n.Get(0), 4.0);
  EXPECT_EQ(n.Get(7), 11.0);
  Tensor c = t.Narrow(2, 1, 2);  // strided: a copy
  EXPECT_NE(c.storage_id(), t.storage_id());
  EXPECT_EQ(c.ToDoubleVector(), (std::vector<double>{1, 2, 5, 6, 9, 10}));
  EXPECT_THROW(t.Reshape({5, 5}), InvalidArgument);
  EXPECT_THROW(t.Narrow(2, 3, 2), InvalidArgument);
}

// Naive broadcast of `src` (shape s, right-aligned) to shape t, for the Expand tests.
std::vector<double> NaiveBroadcast(const std::vector<double>& src, const Shape& s, const Shape& t) {
  std::vector<double> out(static_cast<size_t>(ShapeNumel(t)));
  const size_t off = t.size() - s.size();
  for (int64_t i = 0; i < ShapeNumel(t); ++i) {
    int64_t rem = i, src_index = 0, src_stride = 1;
    for (int d = static_cast<int>(t.size()) - 1; d >= 0; --d) {
      const int64_t index = rem % t[d];
      rem /= t[d];
      if (d >= static_cast<int>(off)) {
        const int64_t extent = s[d - off];
        src_index += (extent == 1 ? 0 : index) * src_stride;
        src_stride *= extent;
      }
    }
    out[i] = src[src_index];
  }
  return out;
}

TEST(Tensor, ExpandIsALazyBroadcastViewWithExactValues) {
  Rng rng(8);
  const std::vector<std::pair<Shape, Shape>> cases = {
      {{3, 1, 5}, {2, 3, 4, 5}}, {{1}, {4, 3}}, {{}, {3, 5, 7}}, {{7, 1}, {1, 3, 7, 9}}, {{2, 1, 1, 3}, {2, 5, 4, 3}}};
  for (const auto& [from, to] : cases) {
    for (DType dtype : {DType::kF32, DType::kF64}) {
      Tensor src = Tensor::Rand(from, -1, 1, &rng, dtype);
      const std::vector<double> expected = NaiveBroadcast(src.ToDoubleVector(), from, to);
      Tensor e = src.Expand(to);
      EXPECT_TRUE(e.is_expanded());
      EXPECT_EQ(e.shape(), to);
      Tensor d = e.Detach();  // a view of a view stays lazy
      EXPECT_TRUE(d.is_expanded());
      Tensor copy = Tensor::Empty(to, dtype);
      copy.CopyFrom(e);  // reads through without materialising
      EXPECT_TRUE(e.is_expanded());
      EXPECT_EQ(copy.ToDoubleVector(), expected) << ShapeString(from) << " -> " << ShapeString(to);
      EXPECT_EQ(e.Clone().ToDoubleVector(), expected);
      EXPECT_TRUE(e.is_expanded());
      EXPECT_EQ(e.ToDoubleVector(), expected);  // element access materialises
      EXPECT_FALSE(e.is_expanded());
      EXPECT_EQ(d.Reshape({-1}).ToDoubleVector(), expected);
    }
  }
  Tensor ints = Tensor::FromVector(std::vector<int64_t>{5, -7}, {2, 1});
  EXPECT_EQ(ints.Expand({2, 3}).ToDoubleVector(), (std::vector<double>{5, 5, 5, -7, -7, -7}));
  // Broadcasting composes: a view of an expanded tensor reads the original source.
  Tensor base = Tensor::FromVector(std::vector<float>{1, 2, 3}, {3, 1});
  Tensor twice = base.Expand({3, 4}).Expand({2, 3, 4});
  EXPECT_EQ(twice.ToDoubleVector(), NaiveBroadcast({1, 2, 3}, {3, 1}, {2, 3, 4}));
  // Writing through a materialised view never changes the source.
  Tensor w = base.Expand({3, 2});
  w.data<float>()[0] = 100.0f;
  EXPECT_EQ(base.Get(0), 1.0);
  EXPECT_EQ(w.Get(0), 100.0);
  EXPECT_EQ(w.Get(1), 1.0);
  EXPECT_THROW(base.Expand({3, 2, 2}), InvalidArgument);  // 3 does not broadcast to 2
  EXPECT_THROW(base.Expand({4}), InvalidArgument);        // fewer dims
  EXPECT_THROW(base.Expand({1, 1, 1, 1, 3, 1}), InvalidArgument);
}

TEST(Tensor, ExpandedOperandsAreReadCompactlyByArithmetic) {
  Rng rng(9);
  Tensor src = Tensor::Rand({1, 1, 5, 7}, -1, 1, &rng);
  Tensor other = Tensor::Rand({1, 9, 1, 1}, -1, 1, &rng);
  Tensor full = Tensor::Rand({1, 9, 5, 7}, -1, 1, &rng);
  Tensor e = src.Expand({1, 9, 5, 7});
  Tensor plain = e.Clone();
  EXPECT_EQ(Mul(e, other).ToDoubleVector(), Mul(plain, other).ToDoubleVector());
  EXPECT_EQ(Add(full, e).ToDoubleVector(), Add(full, plain).ToDoubleVector());
  EXPECT_EQ(Div(e, full).ToDoubleVector(), Div(plain, full).ToDoubleVector());
  EXPECT_EQ(Sub(e, e).ToDoubleVector(), Sub(plain, plain).ToDoubleVector());
  EXPECT_TRUE(e.is_expanded());  // none of them needed the full buffer
  // A scalar expanded to a big shape, against a plain tensor of the same shape.
  Tensor s = Tensor::Scalar(0.25).Expand({1, 9, 5, 7});
  EXPECT_EQ(Mul(s, full).ToDoubleVector(), Mul(Tensor::Full({1, 9, 5, 7}, 0.25), full).ToDoubleVector());
  EXPECT_TRUE(s.is_expanded());
}

TEST(Tensor, BufferPoolReusesFreedBuffers) {
  { Tensor warm = Tensor::Empty({1000, 37}); }
  const BufferUsage before = GetBufferUsage();
  for (int i = 0; i < 5; ++i) Tensor t = Tensor::Empty({1000, 37});
  const BufferUsage after = GetBufferUsage();
  EXPECT_EQ(after.allocations, before.allocations);
  EXPECT_EQ(after.reuses, before.reuses + 5);
}

TEST(Autograd, ChainRuleThroughSharedSubexpression) {
  Tensor x = Tensor::FromVector(std::vector<double>{1.0, -2.0, 3.0}, {3}).set_requires_grad(true);
  Tensor y = Mul(x, x);              // x^2
  Tensor z = Sum(Add(y, Mul(y, x)));  // sum x^2 + x^3
  z.Backward();
  const std::vector<double> g = x.grad().ToDoubleVector();
  EXPECT_DOUBLE_EQ(g[0], 2 * 1.0 + 3 * 1.0);
  EXPECT_DOUBLE_EQ(g[1], 2 * -2.0 + 3 * 4.0);
  EXPECT_DOUBLE_EQ(g[2], 2 * 3.0 + 3 * 9.0);
  // Gradients accumulate over two backward passes.
  Sum(x).Backward();
  EXPECT_DOUBLE_EQ(x.grad().ToDoubleVector()[0], 6.0);
}

TEST(Autograd, ErrorsAreClear) {
  Tensor a = Tensor::Ones({2});
  try {
    Sum(a).Backward();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("does not require grad"), std::string::npos);
  }
  Tensor b = Tensor::Ones({2}).set_requires_grad(true);
  EXPECT_THROW(Mul(b, b).Backward(), InvalidArgument);  // not a scalar
  Tensor s = Sum(Mul(b, b));
  s.Backward();
  EXPECT_THROW(s.Backward(), InvalidArgument);  // graph consumed
  try {
    Add(Tensor::Ones({2, 3}), Tensor::Ones({4}));
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("Add: shapes [2, 3] and [4]"), std::string::npos);
  }
  EXPECT_THROW(Add(Tensor::Ones({2}), Tensor::Ones({2}, DType::kF64)), InvalidArgument);
}

TEST(Autograd, NoGradGuardRecordsNothing) {
  Tensor w = Tensor::Ones({3}).set_requires_grad(true);
  {
    NoGradGuard guard;
    Tensor y = Mul(w, w);
    EXPECT_FALSE(y.requires_grad());
    EXPECT_TRUE(y.is_leaf());
  }
  EXPECT_TRUE(Mul(w, w).requires_grad());
}

TEST(Autograd, BroadcastGradientsSumBack) {
  Rng rng(1);
  Tensor a = Tensor::Randn({2, 3, 4}, &rng, DType::kF64).set_requires_grad(true);
  Tensor b = Tensor::Randn({3, 1}, &rng, DType::kF64).set_requires_grad(true);
  Sum(Mul(a, b)).Backward();
  ASSERT_EQ(b.grad().shape(), (Shape{3, 1}));
  double expect = 0.0;
  for (int n = 0; n < 2; ++n)
    for (int k = 0; k < 4; ++k) expect += a.Get((n * 3 + 1) * 4 + k);
  EXPECT_NEAR(b.grad().Get(1), expect, 1e-12);
}

TEST(Determinism, SameResultForOneAndTwoThreads) {
  auto run = [](int threads) {
    SetNumThreads(threads);
    Rng rng(3);
    Tensor x = Tensor::Randn({2, 5, 33, 37}, &rng).set_requires_grad(true);
    Tensor w = Tensor::Randn({7, 5, 3, 3}, &rng).set_requires_grad(true);
    Conv2dParams p;
    p.padding = {1, 1};
    Tensor y = Sum(Mul(Conv2d(x, w, Tensor(), p), Conv2d(x, w, Tensor(), p)));
    y.Backward();
    std::vector<double> out = w.grad().ToDoubleVector();
    out.push_back(y.item());
    const std::vector<double> gx = x.grad().ToDoubleVector();
    out.insert(out.end(), gx.begin(), gx.end());
    SetNumThreads(0);
    return out;
  };
  EXPECT_EQ(run(1), run(2));
}

}  // namespace
}  // namespace stereo::nn
