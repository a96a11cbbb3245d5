// One table of every differentiable op (ggml's test-backend-ops idea): each row names an op, how
// to build its inputs (shapes, ranges) and whether it has kinks. Every row runs the same four
// checks, so a new op is one row:
//   1. float64 finite-difference gradient check (kinks skipped by the checker);
//   2. float32 forward against the float64 forward (the reference), relative tolerance per row;
//   3. float32 gradients against float64 gradients;
//   4. float32 forward and gradients bit-identical for 1 and 2 threads.
// The per-op naive references (ops_forward_test, lac_ops_test, golden_test) stay where they are.
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/parallel.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

struct InputSpec {
  Shape shape;
  double lo = -1.0, hi = 1.0;
};

struct OpCase {
  std::string name;
  std::vector<InputSpec> inputs;
  std::function<Tensor(const std::vector<Tensor>&)> f;
  double f32_tolerance = 1e-5;  // max |f32 - f64| relative to max |f64| (forward and gradients)
  // false for an op whose backward is deliberately not the derivative (ScaleGradient): the check
  // must then fail, which also shows the checker catches a wrong gradient.
  bool true_gradient = true;
};

Tensor Make(const InputSpec& s, uint64_t seed, DType dtype) {
  Rng rng(seed);
  return Tensor::Rand(s.shape, s.lo, s.hi, &rng, dtype).set_requires_grad(true);
}

std::vector<Tensor> MakeInputs(const OpCase& c, DType dtype) {
  std::vector<Tensor> in;
  for (size_t i = 0; i < c.inputs.size(); ++i) in.push_back(Make(c.inputs[i], 100 + i, dtype));
  return in;
}

// Forward output and every input gradient (of <f, probe>) as one flat list.
std::vector<double> Evaluate(const OpCase& c, DType dtype) {
  std::vector<Tensor> in = MakeInputs(c, dtype);
  Tensor out = c.f(in);
  Rng rng(7);
  Tensor probe = Tensor::Rand(out.shape(), -1, 1, &rng, dtype);
  Dot(out, probe).Backward();
  std::vector<double> all = out.ToDoubleVector();
  for (const Tensor& t : in) {
    if (!t.grad().defined()) continue;
    std::vector<double> g = t.grad().ToDoubleVector();
    all.insert(all.end(), g.begin(), g.end());
  }
  return all;
}

std::vector<OpCase> Cases() {
  using V = std::vector<Tensor>;
  Conv2dParams c2;
  c2.padding = {1, 1};
  c2.stride = {2, 1};
  Conv3dParams c3;
  c3.padding = {1, 1, 1};
  ConvTranspose3dParams t3;
  t3.stride = {2, 2, 2};
  t3.padding = {1, 1, 1};
  t3.output_padding = {1, 1, 1};
  return {
      {"add_broadcast", {{{2, 3, 5}}, {{3, 1}}}, [](const V& v) { return Add(v[0], v[1]); }},
      {"mul_broadcast", {{{2, 1, 5}}, {{2, 3, 1}}}, [](const V& v) { return Mul(v[0], v[1]); }},
      {"div", {{{3, 5}}, {{3, 1}, 0.5, 2.0}}, [](const V& v) { return Div(v[0], v[1]); }},
      {"relu", {{{3, 5, 7}}}, [](const V& v) { return Relu(v[0]); }},
      {"leaky_relu", {{{3, 5, 7}}}, [](const V& v) { return LeakyRelu(v[0], 0.2); }},
      {"sigmoid", {{{3, 5, 7}, -4, 4}}, [](const V& v) { return Sigmoid(v[0]); }},
      {"exp_log", {{{3, 5}, 0.5, 2}}, [](const V& v) { return Log(Exp(v[0])); }},
      {"log_shifted", {{{3, 5}, 0.0, 1.0}}, [](const V& v) { return LogShifted(v[0], 1e-2); }},
      {"sum_dim", {{{3, 5, 7}}}, [](const V& v) { return Sum(v[0], 1); }},
      {"mean_dim", {{{3, 5, 7}}}, [](const V& v) { return Mean(v[0], 2, true); }},
      {"softmax", {{{2, 7, 3, 5}, -3, 3}}, [](const V& v) { return Softmax(v[0], 1); }},
      {"log_softmax", {{{2, 7, 3, 5}, -3, 3}}, [](const V& v) { return LogSoftmax(v[0], 1); }},
      {"concat", {{{1, 2, 3, 5}}, {{1, 3, 3, 5}}}, [](const V& v) { return Concat({v[0], v[1]}, 1); }},
      {"pad", {{{1, 2, 3, 5}}}, [](const V& v) { return Pad(v[0], {1, 2, 0, 3}); }},
      {"permute", {{{2, 3, 4}}}, [](const V& v) { return Permute(v[0], {2, 0, 1}); }},
      {"conv2d", {{{1, 3, 7, 6}}, {{4, 3, 3, 3}}, {{4}}},
       [c2](const V& v) { return Conv2d(v[0], v[1], v[2], c2); }},
      {"conv3d", {{{1, 2, 4, 5, 3}}, {{3, 2, 3, 3, 3}}, {{3}}},
       [c3](const V& v) { return Conv3d(v[0], v[1], v[2], c3); }},
      {"conv_transpose3d", {{{1, 3, 2, 3, 2}}, {{3, 2, 3, 3, 3}}, {{2}}},
       [t3](const V& v) { return ConvTranspose3d(v[0], v[1], v[2], t3); }},
      {"batch_norm_train", {{{2, 3, 4, 5}}, {{3}, 0.5, 1.5}, {{3}}},
       [](const V& v) { return BatchNorm(v[0], v[1], v[2], Tensor(), Tensor(), true); }, 1e-4},
      {"l2_normalize", {{{1, 4, 3, 5}}}, [](const V& v) { return L2NormalizeChannels(v[0]); }},
      {"max_pool", {{{1, 2, 6, 7}}}, [](const V& v) { return MaxPool2d(v[0], 2, 2); }},
      {"upsample_nearest", {{{1, 2, 3, 4}}}, [](const V& v) { return UpsampleNearest2x(v[0]); }},
      {"bilinear", {{{1, 2, 4, 5}}}, [](const V& v) { return InterpolateBilinear(v[0], 7, 9, false); }},
      {"trilinear", {{{1, 1, 3, 4, 5}}}, [](const V& v) { return InterpolateTrilinear(v[0], 6, 8, 9, true); }},
      {"grid_sample", {{{1, 2, 5, 6}}, {{1, 3, 4, 2}, -1.1, 1.1}},
       [](const V& v) { return GridSample(v[0], v[1], false); }},
      {"concat_volume", {{{1, 3, 4, 7}}, {{1, 3, 4, 7}}}, [](const V& v) { return ConcatCostVolume(v[0], v[1], 5); }},
      {"gwc_volume", {{{1, 4, 4, 7}}, {{1, 4, 4, 7}}},
       [](const V& v) { return GroupCorrelationVolume(v[0], v[1], 5, 2); }},
      {"lsp_affinity", {{{1, 3, 6, 7}}}, [](const V& v) { return LspAffinity(v[0], 3, 2); }},
      {"smooth_l1", {{{1, 3, 5}, -3, 3}, {{1, 3, 5}, -3, 3}},
       [](const V& v) { return MaskedSmoothL1(v[0], v[1], Tensor::Ones(v[0].shape(), v[0].dtype())); }},
      {"disparity_regression_window", {{{1, 9, 3, 4}, 0.05, 1.0}},
       [](const V& v) { return DisparityRegression(v[0], 2); }},
      {"disparity_regression_full", {{{1, 9, 3, 4}, 0.05, 1.0}},
       [](const V& v) { return DisparityRegression(v[0], 0); }},
      {"cost_reassemble", {{{1, 5, 4, 6}}, {{1, 4, 4, 6}, -2, 2}, {{1, 2, 4, 6}, 0.1, 1.0}},
       [](const V& v) { return CostReassemble(v[0], v[1], v[2]); }, 1e-4},
      {"scale_gradient", {{{3, 4}}}, [](const V& v) { return ScaleGradient(Mul(v[0], v[0]), 0.01); }, 1e-5, false},
  };
}

class OpTable : public ::testing::TestWithParam<OpCase> {};

TEST_P(OpTable, GradientMatchesFiniteDifferencesInFloat64) {
  const OpCase& c = GetParam();
  SetNumThreads(1);
  GradCheckOptions o;
  o.max_skipped_fraction = 0.35;
  const GradCheckResult r = CheckGradients(c.f, MakeInputs(c, DType::kF64), o);
  SetNumThreads(-1);
  EXPECT_EQ(r.ok, c.true_gradient) << c.name << ": " << r.message;
  EXPECT_GT(r.checked, 0) << c.name;
}

TEST_P(OpTable, Float32AgreesWithTheFloat64Reference) {
  const OpCase& c = GetParam();
  const std::vector<double> f32 = Evaluate(c, DType::kF32), f64 = Evaluate(c, DType::kF64);
  ASSERT_EQ(f32.size(), f64.size()) << c.name;
  double worst = 0, scale = 1e-30;
  for (size_t i = 0; i < f64.size(); ++i) {
    worst = std::max(worst, std::fabs(f32[i] - f64[i]));
    scale = std::max(scale, std::fabs(f64[i]));
  }
  EXPECT_LE(worst, c.f32_tolerance * scale) << c.name;
}

TEST_P(OpTable, Float32ResultsDoNotDependOnTheThreadCount) {
  const OpCase& c = GetParam();
  SetNumThreads(1);
  const std::vector<double> one = Evaluate(c, DType::kF32);
  SetNumThreads(2);
  const std::vector<double> two = Evaluate(c, DType::kF32);
  SetNumThreads(-1);
  EXPECT_EQ(one, two) << c.name;
}

INSTANTIATE_TEST_SUITE_P(EveryOp, OpTable, ::testing::ValuesIn(Cases()),
                         [](const ::testing::TestParamInfo<OpCase>& info) { return info.param.name; });

}  // namespace
}  // namespace stereo::nn
