// LaC + GA-Net-deep: parameter counts, the official names of its GANet part, a valid final
// distribution where GA-Net's LGA head gives a signed one (and a NaN cross-entropy), the loss,
// and training on a tiny synthetic pair.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/models/lac_ganet.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/optim.h"

namespace stereo::nn::models {
namespace {

// Ours (LSP full, CSR N = 2): GANet-deep without the two LGA filter heads (2 x 13,136), plus the
// LSP branch and CSR. Counted by hand:
//   LSP per level: embedding 3x3 32->64 (18,432) + BN (128) + 1x1 64->64 (4,096) = 22,656;
//                  StructureFeature 4 dilations x (8->4 1x1 conv 32 + BN 8) = 160    x 3 levels
//   lsp_fuse: 1x1 48->16 (768) + BN (32); cost_agg.conv_start grows by 32 x 32 x 27 (27,648)
//   CSR (refine_module, as LaC-GwcNet's with N = 2): kLacCsrParameters
// The figures are asserted below one by one so a change of any part shows which.
constexpr int64_t kLspParameters = 3 * (22656 + 160) + 768 + 32 + 27648;
constexpr int64_t kLgaHeadParameters = 2 * 13136;

LacGanetOptions Small(LspMode lsp, RefineMode refine) {
  LacGanetOptions o;
  o.max_disparity = 24;
  o.lsp = lsp;
  o.refine = refine;
  o.seed = 7;
  return o;
}

int64_t Count(const Module& net, const std::string& prefix) {
  int64_t n = 0;
  for (const auto& [key, t] : net.NamedParameters()) n += key.rfind(prefix, 0) == 0 ? t.numel() : 0;
  return n;
}

TEST(LacGanet, WithoutLspAndCsrItIsGanetDeepWithTheOfficialNames) {
  LacGanetOptions o;
  o.lsp = LspMode::kNone;
  o.refine = RefineMode::kNone;
  o.unimodal = false;
  LacGanet net(o);
  EXPECT_EQ(net.NumParameters(), kGanetDeepParameters);
  GanetDeep plain;
  const NamedTensors a = net.StateDict(), b = plain.StateDict();
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    EXPECT_EQ(a[i].second.shape(), b[i].second.shape()) << a[i].first;
  }
}

TEST(LacGanet, ParameterCountOfEachPart) {
  LacGanet net(LacGanetOptions{});
  const int64_t lsp = Count(net, "embedding_l") + Count(net, "to_sf_l") + Count(net, "lsp_fuse.");
  EXPECT_EQ(lsp + 27648, kLspParameters);
  const int64_t csr = Count(net, "refine_module.");
  EXPECT_EQ(Count(net, "guidance.weight_lg"), 0);
  EXPECT_EQ(net.NumParameters(), kGanetDeepParameters - kLgaHeadParameters + kLspParameters + csr);
  std::printf("LaC + GANet-deep: %lld parameters (GANet-deep %lld - LGA heads %lld + LSP %lld + CSR %lld)\n",
              static_cast<long long>(net.NumParameters()), static_cast<long long>(kGanetDeepParameters),
              static_cast<long long>(kLgaHeadParameters), static_cast<long long>(kLspParameters),
              static_cast<long long>(csr));
  EXPECT_EQ(net.NumParameters(), kLacGanetParameters);
}

double MinOf(const Tensor& t) {
  double m = INFINITY;
  for (double v : t.ToDoubleVector()) m = std::min(m, v);
  return m;
}

double CrossEntropy(const Tensor& prob, const Tensor& gt) {
  const Tensor mask = Tensor::Ones(gt.shape());
  return LaplacianCrossEntropy(Log(AddScalar(prob, 1e-8)), gt, mask, 2.0).item();
}

// The reason CSR replaces LGA: GA-Net's final distribution, L1-normalise(LGA2(softmin(LGA2(c)))),
// mixes probabilities with signed filter weights, so with random (or any not-all-positive)
// filters some bins are negative and log p is NaN; the CSR output is a softmax over re-assembled
// logits, so it is positive, sums to 1 and its cross-entropy is finite.
TEST(LacGanet, KeepsAValidDistributionWhereTheLgaHeadDoesNot) {
  SetNumThreads(0);
  Rng rng(21);
  const Tensor l = Tensor::Randn({1, 3, 48, 96}, &rng), r = Tensor::Randn({1, 3, 48, 96}, &rng);
  const Tensor gt = Tensor::Rand({1, 48, 96}, 0.0, 23.0, &rng);
  NoGradGuard no_grad;
  LacGanet ours(Small(LspMode::kFull, RefineMode::kCsr));
  ours.Eval();
  const LacGanetOutput o = ours.Run(l, r);
  ASSERT_EQ(o.probability.shape(), (Shape{1, 25, 48, 96}));
  EXPECT_GE(MinOf(o.probability), 0.0);
  const Tensor sums = Sum(o.probability, 1);
  for (int64_t i = 0; i < sums.numel(); ++i) ASSERT_NEAR(sums.Get(i), 1.0, 1e-5) << i;
  EXPECT_TRUE(std::isfinite(CrossEntropy(o.probability, gt)));

  LacGanet lga(Small(LspMode::kFull, RefineMode::kNone));
  lga.Eval();
  const LacGanetOutput g = lga.Run(l, r);
  const double lowest = MinOf(g.probability);
  std::printf("LGA head: lowest probability %.4g, cross-entropy %g\n", lowest, CrossEntropy(g.probability, gt));
  EXPECT_LT(lowest, -1e-4);
  EXPECT_TRUE(std::isnan(CrossEntropy(g.probability, gt)));
  // Re-assembling that signed distribution (CSR after LGA) keeps negative bins.
  const Tensor reassembled = CostReassemble(g.probability, o.offset, o.modulation);
  EXPECT_LT(MinOf(reassembled), -1e-4);
}

TEST(LacGanet, OutputsInTrainingAndEval) {
  SetNumThreads(0);
  LacGanet net(Small(LspMode::kFull, RefineMode::kCsr));
  Rng rng(4);
  const Tensor l = Tensor::Randn({1, 3, 48, 96}, &rng), r = Tensor::Randn({1, 3, 48, 96}, &rng);
  net.Train();
  const LacGanetOutput out = net.Run(l, r);
  ASSERT_EQ(out.disparities.size(), 3u);
  ASSERT_EQ(out.probabilities.size(), 3u);
  EXPECT_EQ(out.left_lsp.size(), 3u);
  EXPECT_EQ(out.left_lsp[0].shape(), (Shape{1, 16, 16, 32}));
  EXPECT_EQ(out.offset.shape(), (Shape{1, 4, 48, 96}));
  const Tensor gt = Tensor::Rand({1, 48, 96}, 0.0, 23.0, &rng);
  const LacGanetLoss loss = net.Loss(out, gt);
  EXPECT_EQ(loss.smooth_l1.size(), 3u);
  EXPECT_EQ(loss.cross_entropy.size(), 3u);
  // total = 0.1 * (0.2 / 0.6 / 1.0 smooth-L1) + (0.2 / 0.6 / 1.0 cross-entropy)
  double expected = 0.0;
  for (int k = 0; k < 3; ++k) {
    expected += kGanetLossWeights[k] * (0.1 * loss.smooth_l1[k].item() + loss.cross_entropy[k].item());
  }
  EXPECT_NEAR(loss.total.item(), expected, 1e-4 * std::fabs(expected));
  loss.total.Backward();
  // The LSP branch learns (its embeddings get gradients) and sends none into the feature net
  // through the detached levels; CSR's U-Net learns too.
  double lsp_grad = 0.0, csr_grad = 0.0;
  for (const auto& [key, t] : net.NamedParameters()) {
    if (!t.grad().defined()) continue;
    for (double v : t.grad().ToDoubleVector()) {
      if (key.rfind("embedding_l", 0) == 0) lsp_grad += std::fabs(v);
      if (key.rfind("refine_module.", 0) == 0) csr_grad += std::fabs(v);
    }
  }
  EXPECT_GT(lsp_grad, 0.0);
  EXPECT_GT(csr_grad, 0.0);
  net.Eval();
  NoGradGuard no_grad;
  const LacGanetOutput eval = net.Run(l, r);
  EXPECT_EQ(eval.disparities.size(), 1u);
  EXPECT_EQ(eval.disparity.shape(), (Shape{1, 48, 96}));
}

TEST(LacGanet, OverfitsATinySyntheticPair) {
  // A textured left image and its copy shifted by 4 px: constant disparity 4. Fixed seeds.
  SetNumThreads(0);
  LacGanetOptions o = Small(LspMode::kFull, RefineMode::kCsr);
  o.max_disparity = 12;
  LacGanet net(o);
  Rng rng(3);
  const int64_t h = 48, w = 96, shift = 4;
  const Tensor wide = Tensor::Randn({1, 3, h, w + shift}, &rng);
  const Tensor left = wide.Narrow(3, shift, w).Clone().Detach(), right = wide.Narrow(3, 0, w).Clone().Detach();
  const Tensor gt = Tensor::Full({1, h, w}, static_cast<double>(shift));
  Adam adam({{net.Parameters()}}, AdamOptions{});
  net.Train();
  double first = 0.0, last = 0.0;
  for (int step = 0; step < 12; ++step) {
    adam.ZeroGrad();
    const Tensor loss = net.Loss(net.Run(left, right), gt).total;
    loss.Backward();
    adam.Step();
    if (step == 0) first = loss.item();
    last = loss.item();
  }
  // The cross-entropy cannot fall below the entropy of its Laplacian target (b = 2 over the 13
  // bins, gt = 4), weighted 0.2 + 0.6 + 1.0: the loss's floor. Its excess must fall 4x.
  double z = 0.0, entropy = 0.0;
  for (int d = 0; d <= 12; ++d) z += std::exp(-std::fabs(d - 4.0) / 2.0);
  for (int d = 0; d <= 12; ++d) {
    const double q = std::exp(-std::fabs(d - 4.0) / 2.0) / z;
    entropy -= q * std::log(q + 1e-8);
  }
  const double floor = 1.8 * entropy;
  std::printf("LaC + GANet tiny overfit: loss %.4f -> %.4f in 12 Adam steps (floor %.4f)\n", first, last, floor);
  EXPECT_TRUE(std::isfinite(last));
  EXPECT_LT(last - floor, 0.25 * (first - floor));
}

TEST(LacGanet, BadOptionsAndInputsAreNamed) {
  std::string error;
  LacGanetOptions o;
  o.refine = RefineMode::kDsr;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("none or csr"), std::string::npos) << error;
  o = LacGanetOptions{};
  o.lsp = LspMode::kSingle;
  EXPECT_FALSE(o.IsValid(&error));
  o = LacGanetOptions{};
  o.max_disparity = 100;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("multiple of 12"), std::string::npos) << error;
  EXPECT_THROW(LacGanet{o}, InvalidArgument);
  LacGanet net(Small(LspMode::kFull, RefineMode::kCsr));
  Rng rng(1);
  try {
    net.Run(Tensor::Randn({1, 3, 50, 96}, &rng), Tensor::Randn({1, 3, 50, 96}, &rng));
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("multiple of 48"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace stereo::nn::models
