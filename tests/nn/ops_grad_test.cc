// Finite-difference gradient checks (float64) for every differentiable op, on odd shapes.
#include <gtest/gtest.h>

#include "stereo/base/parallel.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

using Inputs = std::vector<Tensor>;

Tensor R(const Shape& shape, uint64_t seed, double lo = -1.0, double hi = 1.0) {
  Rng rng(seed);
  return Tensor::Rand(shape, lo, hi, &rng, DType::kF64).set_requires_grad(true);
}

void ExpectGrad(const std::function<Tensor(const Inputs&)>& f, const Inputs& in, double tol = 1e-6) {
  // Thousands of tiny forward passes: one thread avoids scheduling overhead on a busy machine
  // (thread-count independence is tested separately in tensor_test).
  SetNumThreads(1);
  GradCheckOptions o;
  o.abs_tolerance = tol;
  o.rel_tolerance = tol;
  const GradCheckResult r = CheckGradients(f, in, o);
  EXPECT_TRUE(r.ok) << r.message << " (checked " << r.checked << ", skipped " << r.skipped << ")";
  EXPECT_GT(r.checked, 0);
}

TEST(OpsGrad, BroadcastArithmetic) {
  ExpectGrad([](const Inputs& v) { return Add(v[0], v[1]); }, {R({1, 3, 5}, 1), R({3, 1}, 2)});
  ExpectGrad([](const Inputs& v) { return Sub(v[0], v[1]); }, {R({2, 3, 1}, 3), R({5}, 4)});
  ExpectGrad([](const Inputs& v) { return Mul(v[0], v[1]); }, {R({2, 1, 5}, 5), R({2, 3, 1}, 6)});
  ExpectGrad([](const Inputs& v) { return Div(v[0], v[1]); }, {R({3, 5}, 7), R({3, 1}, 8, 0.5, 2.0)});
  ExpectGrad([](const Inputs& v) { return MulScalar(AddScalar(v[0], 0.3), -2.0); }, {R({7}, 9)});
}

TEST(OpsGrad, ExpandAndArithmeticOnExpandedOperands) {
  ExpectGrad([](const Inputs& v) { return v[0].Expand({2, 3, 4, 5}); }, {R({3, 1, 5}, 40)});
  ExpectGrad([](const Inputs& v) { return Mul(v[0].Expand({3, 4, 5}), v[1]); }, {R({4, 1}, 41), R({3, 1, 5}, 42)});
  // Reduction backward rules return broadcast views; the next rule reads them compactly.
  ExpectGrad([](const Inputs& v) { return Mul(Sum(v[0], 1, true), v[1]); }, {R({2, 5, 3}, 43), R({1, 4, 1}, 44)});
  ExpectGrad([](const Inputs& v) { return Mul(Mean(v[0], 0), v[1]); }, {R({3, 5, 7}, 45), R({5, 7}, 46)});
  ExpectGrad([](const Inputs& v) { return Sum(Mul(Softmax(v[0], 1), v[1]), 1); },
             {R({1, 7, 3, 5}, 47, -2, 2), R({1, 7, 1, 1}, 48)});
}

TEST(OpsGrad, Activations) {
  ExpectGrad([](const Inputs& v) { return Relu(v[0]); }, {R({1, 3, 5, 7, 9}, 10)});
  ExpectGrad([](const Inputs& v) { return LeakyRelu(v[0], 0.1); }, {R({3, 5, 7}, 11)});
  ExpectGrad([](const Inputs& v) { return Sigmoid(v[0]); }, {R({3, 5, 7}, 12, -4, 4)});
  ExpectGrad([](const Inputs& v) { return Exp(v[0]); }, {R({3, 5}, 13)});
  ExpectGrad([](const Inputs& v) { return Log(v[0]); }, {R({3, 5}, 14, 0.5, 2)});
  ExpectGrad([](const Inputs& v) { return Sqrt(Square(v[0])); }, {R({3, 5}, 15, 0.5, 2)});
  ExpectGrad([](const Inputs& v) { return Abs(v[0]); }, {R({3, 5}, 16)});
}

TEST(OpsGrad, Reductions) {
  ExpectGrad([](const Inputs& v) { return Sum(v[0]); }, {R({3, 5, 7}, 20)});
  ExpectGrad([](const Inputs& v) { return Mean(v[0]); }, {R({3, 5, 7}, 21)});
  ExpectGrad([](const Inputs& v) { return Sum(v[0], 1); }, {R({3, 5, 7}, 22)});
  ExpectGrad([](const Inputs& v) { return Mean(v[0], -1, true); }, {R({3, 5, 7}, 23)});
  ExpectGrad([](const Inputs& v) { return Softmax(v[0], 1); }, {R({2, 5, 3, 7}, 24, -3, 3)});
  ExpectGrad([](const Inputs& v) { return LogSoftmax(v[0], 2); }, {R({2, 3, 5}, 25, -3, 3)});
}

TEST(OpsGrad, ShapeOps) {
  ExpectGrad([](const Inputs& v) { return Concat({v[0], v[1]}, 1); }, {R({2, 3, 5}, 30), R({2, 1, 5}, 31)});
  ExpectGrad([](const Inputs& v) { return Pad(v[0], {1, 2, 0, 3}); }, {R({2, 3, 5}, 32)});
  ExpectGrad([](const Inputs& v) { return Permute(v[0], {2, 0, 1}); }, {R({2, 3, 5}, 33)});
  ExpectGrad([](const Inputs& v) { return v[0].Narrow(2, 1, 3).Reshape({-1}); }, {R({2, 3, 5}, 34)});
  Tensor index = Tensor::FromVector(std::vector<int64_t>{0, 2, 2, 1, 0, 0, 1, 2}, {2, 2, 2});
  ExpectGrad([index](const Inputs& v) { return Gather(v[0], 1, index); }, {R({2, 3, 2}, 35)});
}

TEST(OpsGrad, Conv2dStridesDilationsGroups) {
  Conv2dParams p;
  p.stride = {2, 1};
  p.padding = {1, 2};
  p.dilation = {1, 2};
  ExpectGrad([p](const Inputs& v) { return Conv2d(v[0], v[1], v[2], p); },
             {R({2, 3, 7, 9}, 40), R({4, 3, 3, 3}, 41), R({4}, 42)});
  Conv2dParams g;
  g.groups = 2;
  g.stride = {3, 2};
  ExpectGrad([g](const Inputs& v) { return Conv2d(v[0], v[1], Tensor(), g); },
             {R({1, 4, 8, 7}, 43), R({6, 2, 2, 3}, 44)});
}

TEST(OpsGrad, Conv3d) {
  Conv3dParams p;
  p.stride = {1, 2, 1};
  p.padding = {1, 0, 1};
  p.dilation = {2, 1, 1};
  ExpectGrad([p](const Inputs& v) { return Conv3d(v[0], v[1], v[2], p); },
             {R({1, 2, 5, 7, 9}, 50), R({3, 2, 3, 3, 3}, 51), R({3}, 52)});
}

TEST(OpsGrad, ConvTranspose3dStride2OutputPadding) {
  ConvTranspose3dParams p;
  p.stride = {2, 2, 2};
  p.padding = {1, 1, 1};
  p.output_padding = {1, 0, 1};
  ExpectGrad([p](const Inputs& v) { return ConvTranspose3d(v[0], v[1], v[2], p); },
             {R({1, 2, 3, 4, 5}, 55), R({2, 3, 3, 3, 3}, 56), R({3}, 57)});
}

TEST(OpsGrad, BatchNormTrainingAndEval) {
  Tensor rm = Tensor::Zeros({3}, DType::kF64), rv = Tensor::Ones({3}, DType::kF64);
  ExpectGrad([](const Inputs& v) { return BatchNorm(v[0], v[1], v[2], Tensor(), Tensor(), true); },
             {R({2, 3, 5, 7}, 60), R({3}, 61), R({3}, 62)});
  ExpectGrad([](const Inputs& v) { return BatchNorm(v[0], Tensor(), Tensor(), Tensor(), Tensor(), true); },
             {R({1, 3, 3, 5, 7}, 63)});
  Tensor m = Tensor::FromVector(std::vector<double>{0.1, -0.2, 0.3}, {3});
  Tensor s = Tensor::FromVector(std::vector<double>{0.5, 1.5, 2.0}, {3});
  ExpectGrad([m, s](const Inputs& v) { return BatchNorm(v[0], v[1], v[2], m, s, false); },
             {R({2, 3, 5, 7}, 64), R({3}, 65), R({3}, 66)});
}

TEST(OpsGrad, L2NormalizeAndLsp) {
  ExpectGrad([](const Inputs& v) { return L2NormalizeChannels(v[0]); }, {R({2, 5, 3, 7}, 70)});
  for (int dilation : {1, 2, 4}) {
    ExpectGrad([dilation](const Inputs& v) { return LspAffinity(v[0], 3, dilation); }, {R({1, 4, 5, 9}, 71)});
  }
  ExpectGrad([](const Inputs& v) { return LspAffinity(v[0], 5, 1); }, {R({1, 3, 6, 7}, 72)});
}

TEST(OpsGrad, Resampling) {
  ExpectGrad([](const Inputs& v) { return MaxPool2d(v[0], 3, 2, 1); }, {R({2, 3, 7, 9}, 80)});
  ExpectGrad([](const Inputs& v) { return UpsampleNearest2x(v[0]); }, {R({1, 2, 3, 5, 7}, 81)});
  for (bool ac : {true, false}) {
    ExpectGrad([ac](const Inputs& v) { return InterpolateBilinear(v[0], 11, 6, ac); }, {R({2, 3, 5, 7}, 82)});
    ExpectGrad([ac](const Inputs& v) { return InterpolateTrilinear(v[0], 7, 3, 13, ac); }, {R({1, 2, 3, 5, 7}, 83)});
    // Grid inside and partly outside the image (zeros padding).
    ExpectGrad([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
               {R({2, 3, 5, 7}, 84), R({2, 4, 3, 2}, 85, -1.2, 1.2)});
  }
}

TEST(OpsGrad, CostVolumes) {
  ExpectGrad([](const Inputs& v) { return ConcatCostVolume(v[0], v[1], 5); }, {R({2, 3, 4, 7}, 90), R({2, 3, 4, 7}, 91)});
  ExpectGrad([](const Inputs& v) { return GroupCorrelationVolume(v[0], v[1], 5, 2); },
             {R({1, 6, 3, 7}, 92), R({1, 6, 3, 7}, 93)});
}

TEST(OpsGrad, Losses) {
  Tensor target = R({2, 3, 5}, 100, -3, 3).Detach();
  Rng rng(101);
  Tensor mask = Tensor::Rand({2, 3, 5}, 0, 1, &rng, DType::kF64);
  for (int64_t i = 0; i < mask.numel(); ++i) mask.data<double>()[i] = mask.Get(i) > 0.3 ? 1.0 : 0.0;
  ExpectGrad([target, mask](const Inputs& v) { return MaskedSmoothL1(v[0], target, mask); }, {R({2, 3, 5}, 102, -3, 3)});
  Tensor gt = R({2, 3, 5}, 103, 0, 6).Detach();
  ExpectGrad([gt, mask](const Inputs& v) { return LaplacianCrossEntropy(LogSoftmax(v[0], 1), gt, mask); },
             {R({2, 7, 3, 5}, 104, -2, 2)});
}

}  // namespace
}  // namespace stereo::nn
