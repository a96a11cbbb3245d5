// Forward passes against naive references on odd sizes, float32 vs float64 agreement,
// thread-count independence and bad-input errors.
#include <cmath>
#include <cstring>
#include <functional>

#include <gtest/gtest.h>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

double MaxAbsDiff(const Tensor& a, const Tensor& b) {
  EXPECT_EQ(a.shape(), b.shape());
  double m = 0.0;
  for (int64_t i = 0; i < a.numel(); ++i) m = std::max(m, std::fabs(a.Get(i) - b.Get(i)));
  return m;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(OpsForward, FastConvMatchesReferenceOnOddSizes) {
  Rng rng(5);
  Tensor x = Tensor::Randn({1, 3, 97, 131}, &rng);
  Tensor w = Tensor::Randn({5, 3, 3, 3}, &rng);
  Tensor b = Tensor::Randn({5}, &rng);
  Conv2dParams p;
  p.padding = {1, 2};
  p.dilation = {1, 2};
  p.stride = {2, 1};
  const Tensor fast = Conv2d(x, w, b, p);
  p.kernels = ConvKernels::kReference;
  const Tensor ref = Conv2d(x, w, b, p);
  EXPECT_LT(MaxAbsDiff(ref, fast), 1e-4);  // float32 sums of 27 terms in a different order
  Tensor v = Tensor::Randn({1, 4, 7, 13, 11}, &rng);
  Tensor wt = Tensor::Randn({4, 3, 3, 3, 3}, &rng);
  ConvTranspose3dParams tp;
  tp.stride = {2, 2, 2};
  tp.padding = {1, 1, 1};
  tp.output_padding = {1, 1, 1};
  const Tensor tfast = ConvTranspose3d(v, wt, Tensor(), tp);
  tp.kernels = ConvKernels::kReference;
  const Tensor tref = ConvTranspose3d(v, wt, Tensor(), tp);
  EXPECT_EQ(tref.shape(), (Shape{1, 3, 14, 26, 22}));
  EXPECT_LT(MaxAbsDiff(tref, tfast), 1e-4);
}

TEST(OpsForward, Float32AgreesWithFloat64) {
  Rng rng(6);
  Tensor x = Tensor::Randn({2, 8, 9, 17}, &rng, DType::kF64);
  Tensor w = Tensor::Randn({8, 8, 3, 3}, &rng, DType::kF64);
  Conv2dParams p;
  p.padding = {1, 1};
  auto net = [&](const Tensor& a, const Tensor& k) {
    Tensor f = Relu(Conv2d(a, k, Tensor(), p));
    return Softmax(GroupCorrelationVolume(f, f, 7, 4), 2);
  };
  const Tensor y64 = net(x, w);
  const Tensor y32 = net(x.To(DType::kF32), w.To(DType::kF32));
  EXPECT_EQ(y32.dtype(), DType::kF32);
  EXPECT_LT(MaxAbsDiff(y64, y32), 1e-5);
}

TEST(OpsForward, CostVolumesMatchNaiveLoops) {
  Rng rng(7);
  const int n = 1, c = 6, h = 5, w = 13, dn = 7, groups = 3;
  Tensor l = Tensor::Randn({n, c, h, w}, &rng), r = Tensor::Randn({n, c, h, w}, &rng);
  const Tensor cat = ConcatCostVolume(l, r, dn);
  const Tensor gwc = GroupCorrelationVolume(l, r, dn, groups);
  auto at = [&](const Tensor& t, int ch, int y, int x) { return t.Get((ch * h + y) * w + x); };
  for (int d = 0; d < dn; ++d)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        for (int ch = 0; ch < c; ++ch) {
          EXPECT_EQ(cat.Get(((ch * dn + d) * h + y) * w + x), x < d ? 0.0 : at(l, ch, y, x));
          EXPECT_EQ(cat.Get((((c + ch) * dn + d) * h + y) * w + x), x < d ? 0.0 : at(r, ch, y, x - d));
        }
        for (int g = 0; g < groups; ++g) {
          double s = 0.0;
          for (int k = 0; k < c / groups; ++k) {
            const int ch = g * (c / groups) + k;
            if (x >= d) s += at(l, ch, y, x) * at(r, ch, y, x - d);
          }
          EXPECT_NEAR(gwc.Get(((g * dn + d) * h + y) * w + x), s / (c / groups), 1e-5);
        }
      }
}

TEST(OpsForward, LspAffinityMatchesNaiveCosines) {
  Rng rng(8);
  const int c = 5, h = 9, w = 11, dil = 2;
  Tensor x = Tensor::Randn({1, c, h, w}, &rng, DType::kF64);
  const Tensor a = LspAffinity(x, 3, dil);
  ASSERT_EQ(a.shape(), (Shape{1, 8, h, w}));
  int j = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      if (dy == 0 && dx == 0) continue;
      for (int y = 0; y < h; ++y)
        for (int xx = 0; xx < w; ++xx) {
          const int ny = y + dy * dil, nx = xx + dx * dil;
          double dot = 0, na = 0, nb = 0;
          if (ny >= 0 && ny < h && nx >= 0 && nx < w) {
            for (int ch = 0; ch < c; ++ch) {
              const double p = x.Get((ch * h + y) * w + xx), q = x.Get((ch * h + ny) * w + nx);
              dot += p * q;
              na += p * p;
              nb += q * q;
            }
            dot /= std::sqrt(na) * std::sqrt(nb);
          }
          EXPECT_NEAR(a.Get((j * h + y) * w + xx), dot, 1e-12);
        }
      ++j;
    }
}

TEST(OpsForward, ArgmaxAndPad) {
  Tensor x = Tensor::FromVector(std::vector<float>{1, 5, 5, 2, 9, 0}, {2, 3});
  EXPECT_EQ(Argmax(x, 1).ToDoubleVector(), (std::vector<double>{1, 1}));  // first of ties
  EXPECT_EQ(Argmax(x, 0).ToDoubleVector(), (std::vector<double>{1, 1, 0}));
  const Tensor p = Pad(Tensor::Ones({1, 2}), {1, 0, 0, 1}, 0.0);
  EXPECT_EQ(p.shape(), (Shape{2, 3}));
  EXPECT_EQ(p.ToDoubleVector(), (std::vector<double>{0, 1, 1, 0, 0, 0}));
}

TEST(OpsForward, BackwardIsThreadCountIndependent) {
  auto run = [](int threads) {
    SetNumThreads(threads);
    Rng rng(11);
    Tensor l = Tensor::Randn({2, 8, 9, 37}, &rng).set_requires_grad(true);
    Tensor r = Tensor::Randn({2, 8, 9, 37}, &rng).set_requires_grad(true);
    Tensor grid = Tensor::Rand({2, 9, 37, 2}, -1.1, 1.1, &rng).set_requires_grad(true);
    Tensor bn_w = Tensor::Ones({4}).set_requires_grad(true);
    Tensor vol = GroupCorrelationVolume(l, GridSample(r, grid, false), 12, 4);
    Tensor y = BatchNorm(vol, bn_w, Tensor(), Tensor(), Tensor(), true);
    Tensor loss = Add(Sum(Mul(y, y)), Sum(LspAffinity(l, 3, 2)));
    loss.Backward();
    std::vector<double> out{loss.item()};
    for (const Tensor& t : {l, r, grid, bn_w}) {
      const auto g = t.grad().ToDoubleVector();
      out.insert(out.end(), g.begin(), g.end());
    }
    SetNumThreads(0);
    return out;
  };
  EXPECT_EQ(run(1), run(2));
}

TEST(OpsForward, BadInputsNameTheOpAndShapes) {
  const Tensor a = Tensor::Zeros({1, 3, 5, 7});
  EXPECT_NE(ErrorOf([&] { Conv2d(a, Tensor::Zeros({4, 2, 3, 3}), Tensor()); }).find("Conv2d: weight [4, 2, 3, 3] expects 2 input channels, input [1, 3, 5, 7] has 3"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { Conv2d(a, Tensor::Zeros({4, 3, 9, 9}), Tensor()); }).find("smaller than the dilated kernel"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Conv3d(a, Tensor::Zeros({4, 3, 3, 3, 3}), Tensor()); }).find("Conv3d: input must be 5-D, got shape [1, 3, 5, 7]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ConcatCostVolume(a, Tensor::Zeros({1, 3, 5, 8}), 4); }).find("ConcatCostVolume: shape mismatch, [1, 3, 5, 7] vs [1, 3, 5, 8]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { GroupCorrelationVolume(a, a, 4, 2); }).find("num_groups = 2 must divide the 3 channels"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Concat({a, Tensor::Zeros({1, 3, 6, 7})}, 1); }).find("Concat: tensor 1 has shape [1, 3, 6, 7]"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Relu(Tensor::Zeros({2}, DType::kI64)); }).find("Relu: input must be F32 or F64"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Mul(a, Tensor::Zeros({1, 3, 5, 7}, DType::kF64)); }).find("Mul: dtype mismatch, F32"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { GridSample(a, Tensor::Zeros({1, 4, 4, 3}), true); }).find("GridSample: grid [1, 4, 4, 3]"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { LspAffinity(a, 4, 1); }).find("odd kernel"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Gather(a, 1, Tensor::Zeros({1, 3, 5, 7})); }).find("index must be I64"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Gather(a, 1, Tensor::Full({1, 1, 1, 1}, 3, DType::kI64)); }).find("index value 3 outside [0, 3)"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { BatchNorm(a, Tensor::Ones({4}), Tensor(), Tensor(), Tensor(), true); }).find("BatchNorm: weight has shape [4], expected [3]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { Softmax(a, 4); }).find("Softmax: dim 4 out of range"), std::string::npos);
}

TEST(OpsForward, GridSampleFarOutsideOrNanIsZero) {
  Tensor x = Tensor::Ones({1, 2, 3, 4});
  Tensor grid = Tensor::FromVector(std::vector<float>{1e30f, 0.f, NAN, 0.f, -5.f, -5.f, 0.f, 0.f}, {1, 1, 4, 2});
  const Tensor y = GridSample(x, grid, false);
  EXPECT_EQ(y.Get(0), 0.0);
  EXPECT_EQ(y.Get(1), 0.0);
  EXPECT_EQ(y.Get(2), 0.0);
  EXPECT_FLOAT_EQ(static_cast<float>(y.Get(3)), 1.0f);  // the centre of an all-ones image
}

TEST(OpsForward, NoGradInferenceKeepsNoHistory) {
  Rng rng(12);
  Tensor w = Tensor::Randn({4, 3, 3, 3}, &rng).set_requires_grad(true);
  Tensor x = Tensor::Randn({1, 3, 16, 16}, &rng);
  const BufferUsage before = GetBufferUsage();
  for (int i = 0; i < 5; ++i) {
    NoGradGuard guard;
    Tensor y = Relu(Conv2d(Relu(Conv2d(x, w, Tensor(), {})), Tensor::Randn({2, 4, 3, 3}, &rng), Tensor(), {}));
    EXPECT_FALSE(y.requires_grad());
  }
  // After the first pass every intermediate buffer comes from the pool: only the first
  // iteration's three buffers (two conv outputs and the random weights) were new; each ReLU writes
  // over the conv output it was handed.
  EXPECT_LE(GetBufferUsage().allocations - before.allocations, 3);
  EXPECT_GE(GetBufferUsage().reuses - before.reuses, 12);
}

TEST(OpsForward, HandedOverActivationsAreOverwrittenOnlyWhenNothingElseSeesThem) {
  Rng rng(13);
  NoGradGuard guard;
  const Tensor x = Tensor::Randn({2, 3, 5, 7}, &rng), b = Tensor::Randn({2, 3, 5, 7}, &rng);
  const Tensor relu = Relu(x), sum = Add(x, b);
  Tensor t = x.Clone();
  const void* buffer = t.raw();
  Tensor r = Relu(std::move(t));  // the only handle: written in place
  EXPECT_EQ(r.raw(), buffer);
  EXPECT_EQ(std::memcmp(r.raw(), relu.raw(), r.nbytes()), 0);
  Tensor s = Add(std::move(r), b);
  EXPECT_EQ(s.raw(), buffer);
  Tensor expected_sum = Add(relu, b);
  EXPECT_EQ(std::memcmp(s.raw(), expected_sum.raw(), s.nbytes()), 0);
  // A second handle (or a view) keeps its values: a new buffer.
  Tensor u = x.Clone();
  const Tensor other = u;
  const Tensor v = Relu(std::move(u));
  EXPECT_NE(v.raw(), other.raw());
  EXPECT_EQ(std::memcmp(other.raw(), x.raw(), x.nbytes()), 0);
  Tensor w = x.Clone();
  const Tensor view = w.Reshape({6, 35});
  EXPECT_NE(Add(std::move(w), b).raw(), view.raw());
  EXPECT_EQ(std::memcmp(view.raw(), x.raw(), x.nbytes()), 0);
  EXPECT_EQ(std::memcmp(sum.raw(), Add(x, b).raw(), sum.nbytes()), 0);
}

TEST(OpsForward, HandedOverInputsAreNotOverwrittenWhileAutogradRecords) {
  Rng rng(14);
  Tensor x = Tensor::Randn({1, 4, 3, 3}, &rng).set_requires_grad(true);
  Tensor y = MulScalar(x, 2.0);  // recorded: has history, so never overwritten
  const void* buffer = y.raw();
  const Tensor saved = y;
  Tensor r = Relu(std::move(y));
  EXPECT_NE(r.raw(), buffer);
  Sum(r).Backward();
  for (int64_t i = 0; i < x.numel(); ++i) EXPECT_EQ(x.grad().Get(i), x.Get(i) > 0 ? 2.0 : 0.0);
}

}  // namespace
}  // namespace stereo::nn
