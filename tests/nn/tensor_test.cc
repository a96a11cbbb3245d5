#include <gtest/gtest.h>

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"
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

TEST(Tensor, BufferPoolReusesFreedBuffers) {
  { Tensor warm = Tensor::Empty({1000, 37}); }
  const BufferPoolStats before = GetBufferPoolStats();
  for (int i = 0; i < 5; ++i) Tensor t = Tensor::Empty({1000, 37});
  const BufferPoolStats after = GetBufferPoolStats();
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
