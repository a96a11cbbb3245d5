// The LaC ops against naive references: DisparityRegression against a per-pixel loop (both
// windows), CostReassemble against the official stacked formulation (clamp, grid_sample per node,
// stack, weighted sum) built from the engine's own differentiable ops, in values and gradients;
// float64 finite-difference checks; 1 vs 2 threads; memory flat in the node count.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

Tensor Rand(const Shape& s, double lo, double hi, uint64_t seed, DType t = DType::kF64) {
  Rng rng(seed);
  return Tensor::Rand(s, lo, hi, &rng, t);
}

double MaxAbsDiff(const Tensor& a, const Tensor& b) {
  EXPECT_EQ(a.shape(), b.shape());
  double worst = 0.0;
  for (int64_t i = 0; i < a.numel(); ++i) worst = std::max(worst, std::fabs(a.Get(i) - b.Get(i)));
  return worst;
}

// ---- DisparityRegression --------------------------------------------------------------------

double NaiveRegression(const Tensor& p, int64_t n, int64_t y, int64_t x, int window) {
  const int64_t d = p.size(1), h = p.size(2), w = p.size(3);
  auto at = [&](int64_t i) { return p.Get(((n * d + i) * h + y) * w + x); };
  if (window == 0) {
    double s = 0;
    for (int64_t i = 0; i < d; ++i) s += at(i) * static_cast<double>(i);
    return s;
  }
  int64_t arg = 0;
  for (int64_t i = 1; i < d; ++i) if (at(i) > at(arg)) arg = i;
  double sum = 0, out = 0;
  for (int k = -window; k <= window; ++k) sum += at(std::clamp<int64_t>(arg + k, 0, d - 1));
  sum += 1e-8;
  for (int k = -window; k <= window; ++k) {
    const int64_t i = std::clamp<int64_t>(arg + k, 0, d - 1);
    out += at(i) / sum * static_cast<double>(i);
  }
  return out;
}

TEST(DisparityRegression, MatchesNaiveLoopForBothWindowsOnOddShapes) {
  for (int window : {0, 1, 5}) {
    Tensor logits = Rand({2, 13, 3, 7}, -3, 3, 11 + window);
    Tensor p = Softmax(logits, 1);
    Tensor out = DisparityRegression(p, window);
    ASSERT_EQ(out.shape(), (Shape{2, 3, 7}));
    for (int64_t n = 0; n < 2; ++n)
      for (int64_t y = 0; y < 3; ++y)
        for (int64_t x = 0; x < 7; ++x)
          EXPECT_NEAR(out.Get((n * 3 + y) * 7 + x), NaiveRegression(p, n, y, x, window), 1e-12) << window;
  }
}

TEST(DisparityRegression, WindowAtTheRangeEndsRepeatsClampedBins) {
  // One pixel, D = 4, the peak at bin 0: window 5 reads bins clamp(-5..5) = 0 x6, 1, 2, 3, 3 x3.
  Tensor p = Tensor::FromVector(std::vector<double>{0.7, 0.1, 0.1, 0.1}, {1, 4, 1, 1});
  const double sum = 6 * 0.7 + 0.1 + 0.1 + 3 * 0.1 + 1e-8;
  const double expected = (0.1 * 1 + 0.1 * 2 + 3 * 0.1 * 3) / sum;
  EXPECT_NEAR(DisparityRegression(p, 5).item(), expected, 1e-12);
}

TEST(DisparityRegression, GradientMatchesFiniteDifferences) {
  for (int window : {0, 2, 5}) {
    Tensor p = Rand({1, 9, 2, 5}, 0.05, 1.0, 3 + window).set_requires_grad(true);
    GradCheckResult r = CheckGradients([&](const std::vector<Tensor>& in) { return DisparityRegression(in[0], window); }, {p});
    EXPECT_TRUE(r.ok) << "window " << window << ": " << r.message;
    EXPECT_GT(r.checked, 50);
  }
}

TEST(DisparityRegression, RejectsBadInput) {
  EXPECT_THROW(DisparityRegression(Tensor::Zeros({2, 3, 4}), 5), InvalidArgument);
  EXPECT_THROW(DisparityRegression(Tensor::Zeros({1, 3, 4, 4}), -1), InvalidArgument);
}

// ---- CostReassemble -------------------------------------------------------------------------

// The official GetValueV2 + weighted sum, written with the engine's generic ops: clamp the
// 1-based positions, normalise to [-1, 1], grid_sample each node, stack the K samples.
Tensor StackedReassemble(const Tensor& value, const Tensor& offset, const Tensor& modulation) {
  const int64_t n = value.size(0), h = value.size(2), w = value.size(3), k_nodes = modulation.size(1);
  std::vector<double> by(static_cast<size_t>(h * w)), bx(static_cast<size_t>(h * w));
  for (int64_t y = 0; y < h; ++y)
    for (int64_t x = 0; x < w; ++x) {
      by[y * w + x] = static_cast<double>(y + 1);
      bx[y * w + x] = static_cast<double>(x + 1);
    }
  const Tensor base_y = Tensor::FromVector(by, {1, 1, h, w}).To(value.dtype());
  const Tensor base_x = Tensor::FromVector(bx, {1, 1, h, w}).To(value.dtype());
  // clamp(p, 0, size - 1) = p - relu(p - (size - 1)) + relu(-p): differentiable like torch.clamp
  // away from the bounds.
  auto clamp = [](const Tensor& p, double hi) { return Add(Sub(p, Relu(AddScalar(p, -hi))), Relu(Neg(p))); };
  Tensor numerator, denominator;
  for (int64_t k = 0; k < k_nodes; ++k) {
    Tensor py = clamp(Add(offset.Narrow(1, k, 1), base_y), static_cast<double>(h - 1));
    Tensor px = clamp(Add(offset.Narrow(1, k_nodes + k, 1), base_x), static_cast<double>(w - 1));
    Tensor gy = AddScalar(MulScalar(py, 2.0 / static_cast<double>(h - 1)), -1.0);
    Tensor gx = AddScalar(MulScalar(px, 2.0 / static_cast<double>(w - 1)), -1.0);
    Tensor grid = Permute(Concat({gx, gy}, 1), {0, 2, 3, 1});  // N x H x W x 2
    Tensor sampled = GridSample(value, grid, false);
    Tensor m = modulation.Narrow(1, k, 1);
    Tensor term = Mul(sampled, m);
    numerator = k == 0 ? term : Add(numerator, term);
    denominator = k == 0 ? m : Add(denominator, m);
  }
  (void)n;
  return Div(numerator, AddScalar(denominator, 1e-8));
}

struct ReassembleCase {
  Shape value;  // N x C x H x W
  int nodes;
  double offset_range;
};

class CostReassembleCase : public ::testing::TestWithParam<ReassembleCase> {};

TEST_P(CostReassembleCase, MatchesTheStackedFormulationInValuesAndGradients) {
  const ReassembleCase c = GetParam();
  const int64_t n = c.value[0], h = c.value[2], w = c.value[3];
  Tensor v1 = Rand(c.value, -2, 2, 5).set_requires_grad(true);
  Tensor o1 = Rand({n, 2 * c.nodes, h, w}, -c.offset_range, c.offset_range, 6).set_requires_grad(true);
  Tensor m1 = Rand({n, c.nodes, h, w}, 0.05, 1.0, 7).set_requires_grad(true);
  Tensor v2 = v1.Detach().Clone().set_requires_grad(true);
  Tensor o2 = o1.Detach().Clone().set_requires_grad(true);
  Tensor m2 = m1.Detach().Clone().set_requires_grad(true);
  Tensor probe = Rand(c.value, -1, 1, 8);
  Tensor fused = CostReassemble(v1, o1, m1);
  Tensor stacked = StackedReassemble(v2, o2, m2);
  EXPECT_LT(MaxAbsDiff(fused, stacked), 1e-12);
  Dot(fused, probe).Backward();
  Dot(stacked, probe).Backward();
  EXPECT_LT(MaxAbsDiff(v1.grad(), v2.grad()), 1e-12);
  EXPECT_LT(MaxAbsDiff(o1.grad(), o2.grad()), 1e-11);
  EXPECT_LT(MaxAbsDiff(m1.grad(), m2.grad()), 1e-12);
}

TEST_P(CostReassembleCase, GradientMatchesFiniteDifferences) {
  const ReassembleCase c = GetParam();
  const int64_t n = c.value[0], h = c.value[2], w = c.value[3];
  Tensor v = Rand(c.value, -2, 2, 15).set_requires_grad(true);
  Tensor o = Rand({n, 2 * c.nodes, h, w}, -c.offset_range, c.offset_range, 16).set_requires_grad(true);
  Tensor m = Rand({n, c.nodes, h, w}, 0.05, 1.0, 17).set_requires_grad(true);
  GradCheckOptions options;
  options.max_skipped_fraction = 0.35;  // bilinear kinks at integer positions, clamp bounds
  GradCheckResult r = CheckGradients(
      [](const std::vector<Tensor>& in) { return CostReassemble(in[0], in[1], in[2]); }, {v, o, m}, options);
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_GT(r.checked, v.numel());
}

TEST_P(CostReassembleCase, Float32ResultsDoNotDependOnTheThreadCount) {
  const ReassembleCase c = GetParam();
  const int64_t n = c.value[0], h = c.value[2], w = c.value[3];
  std::vector<std::vector<double>> runs;
  for (int threads : {1, 2}) {
    SetNumThreads(threads);
    Tensor v = Rand(c.value, -2, 2, 25, DType::kF32).set_requires_grad(true);
    Tensor o = Rand({n, 2 * c.nodes, h, w}, -c.offset_range, c.offset_range, 26, DType::kF32).set_requires_grad(true);
    Tensor m = Rand({n, c.nodes, h, w}, 0.05, 1.0, 27, DType::kF32).set_requires_grad(true);
    Tensor out = CostReassemble(v, o, m);
    Dot(out, Rand(c.value, -1, 1, 28, DType::kF32)).Backward();
    std::vector<double> all = out.ToDoubleVector();
    for (const Tensor& g : {v.grad(), o.grad(), m.grad()}) {
      std::vector<double> gv = g.ToDoubleVector();
      all.insert(all.end(), gv.begin(), gv.end());
    }
    runs.push_back(all);
  }
  SetNumThreads(-1);
  EXPECT_EQ(runs[0], runs[1]);
}

INSTANTIATE_TEST_SUITE_P(Shapes, CostReassembleCase,
                         ::testing::Values(ReassembleCase{{1, 1, 5, 7}, 1, 2.5},   // DSR-like
                                           ReassembleCase{{2, 3, 4, 6}, 2, 1.5},   // CSR-like, batch 2
                                           ReassembleCase{{1, 11, 3, 9}, 3, 4.0},  // > 8 planes per task
                                           ReassembleCase{{1, 2, 6, 5}, 8, 6.0}));  // many nodes, clamping

TEST(CostReassemble, ZeroOffsetsSampleTheNextPixelDiagonallyAsTheOfficialCode) {
  // With the official 1-based base grid, a zero offset reads position (y + 1, x + 1) scaled by
  // size / (size - 1) - 0.5: not the pixel itself. Check one interior value by hand.
  const int64_t h = 4, w = 5;
  std::vector<double> v(static_cast<size_t>(h * w));
  for (int64_t i = 0; i < h * w; ++i) v[i] = static_cast<double>(i * i % 7);
  Tensor value = Tensor::FromVector(v, {1, 1, h, w});
  Tensor offset = Tensor::Zeros({1, 2, h, w}, DType::kF64);
  Tensor m = Tensor::Ones({1, 1, h, w}, DType::kF64);
  Tensor out = CostReassemble(value, offset, m);
  const double uy = 2.0 * h / (h - 1) - 0.5, ux = 3.0 * w / (w - 1) - 0.5;  // pixel (1, 2)
  const int y0 = static_cast<int>(std::floor(uy)), x0 = static_cast<int>(std::floor(ux));
  const double fy = uy - y0, fx = ux - x0;
  auto at = [&](int y, int x) { return v[y * w + x]; };
  const double expected = (1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1)) +
                          fy * ((1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1));
  EXPECT_NEAR(out.Get(1 * w + 2), expected / (1.0 + 1e-8), 1e-12);
}

TEST(CostReassemble, RejectsMismatchedShapes) {
  Tensor v = Tensor::Zeros({1, 4, 6, 8});
  EXPECT_THROW(CostReassemble(v, Tensor::Zeros({1, 3, 6, 8}), Tensor::Zeros({1, 2, 6, 8})), InvalidArgument);
  EXPECT_THROW(CostReassemble(v, Tensor::Zeros({1, 4, 6, 8}), Tensor::Zeros({1, 2, 5, 8})), InvalidArgument);
  EXPECT_THROW(CostReassemble(v, Tensor::Zeros({1, 0, 6, 8}), Tensor::Zeros({1, 0, 6, 8})), InvalidArgument);
}

// Peak live bytes (the pool's counting of every tensor buffer) of one CSR forward + backward on a
// 48 x 24 x 32 volume with K nodes, inputs excluded.
int64_t PeakBytes(int k_nodes, bool fused = true) {
  Tensor v = Rand({1, 48, 24, 32}, -1, 1, 1, DType::kF32).set_requires_grad(true);
  Tensor o = Rand({1, 2 * k_nodes, 24, 32}, -3, 3, 2, DType::kF32).set_requires_grad(true);
  Tensor m = Rand({1, k_nodes, 24, 32}, 0.1, 1, 3, DType::kF32).set_requires_grad(true);
  Tensor probe = Rand({1, 48, 24, 32}, -1, 1, 4, DType::kF32);
  ResetBufferPeaks();
  const int64_t before = GetBufferUsage().live_bytes;
  Dot(fused ? CostReassemble(v, o, m) : StackedReassemble(v, o, m), probe).Backward();
  return GetBufferUsage().peak_live_bytes - before;
}

TEST(CostReassemble, MemoryIsFlatInTheNodeCount) {
  // The stacked formulation holds K sampled volumes (K x 147 KB here) for backward; the fused op
  // may only grow by the gradients of the offset / modulation maps (3 K x 3 KB).
  const int64_t one = PeakBytes(1), eight = PeakBytes(8);
  const int64_t volume = 48 * 24 * 32 * 4, maps = 3 * 24 * 32 * 4;
  EXPECT_LE(eight - one, 7 * maps + volume / 8) << one << " vs " << eight;
  // Output, upstream gradient, value gradient and the small maps: about five volumes, where the
  // stacked formulation of the official code needs several times that at K = 8.
  EXPECT_LT(eight, 6 * volume);
  const int64_t stacked = PeakBytes(8, false);
  EXPECT_LT(2 * eight, stacked) << "fused " << eight << " vs stacked " << stacked;
}

TEST(ScaleGradient, IsIdentityForwardAndScalesBackward) {
  Tensor x = Rand({2, 3}, -1, 1, 9).set_requires_grad(true);
  Tensor y = ScaleGradient(x, 0.01);
  EXPECT_EQ(MaxAbsDiff(y, x), 0.0);
  Sum(Mul(y, y)).Backward();
  for (int64_t i = 0; i < 6; ++i) EXPECT_NEAR(x.grad().Get(i), 0.02 * x.Get(i), 1e-15);
}

}  // namespace
}  // namespace stereo::nn

namespace stereo::nn {
namespace {

TEST(MacCounter, CountsConvolutionForwardMacsInNestedScopes) {
  Tensor x = Tensor::Zeros({2, 3, 9, 7});
  Tensor w = Tensor::Zeros({5, 3, 3, 3});
  Tensor x3 = Tensor::Zeros({1, 4, 6, 5, 7});
  Tensor w3 = Tensor::Zeros({4, 2, 3, 3, 3});  // transposed: Cin 4 -> Cout 2
  MacCounter outer;
  int64_t inner_count = 0;
  {
    MacCounter inner;
    Conv2dParams p;
    p.padding = {1, 1};
    Conv2d(x, w, Tensor(), p);
    inner_count = inner.macs();
  }
  EXPECT_EQ(inner_count, 2 * 5 * 9 * 7 * 3 * 9);
  ConvTranspose3dParams t;
  t.stride = {2, 2, 2};
  t.padding = {1, 1, 1};
  t.output_padding = {1, 1, 1};
  ConvTranspose3d(x3, w3, Tensor(), t);  // each input element meets Cout x 27 weights
  EXPECT_EQ(outer.macs(), inner_count + 4 * 6 * 5 * 7 * 2 * 27);
}

}  // namespace
}  // namespace stereo::nn
