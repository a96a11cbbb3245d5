// GANet-deep against the official forward (tools/make_ganet_reference.py: the official
// models/GANet_deep.py with its CUDA ops re-implemented in PyTorch, float64, a real Middlebury
// crop, maxdisp 48). Weights are drawn on both sides from stereo::nn::Rng seeded with the FNV-1a
// hash of each official parameter name, so a misnamed or misshaped layer fails here; BN running
// statistics (from real activations) come from the file.
#include <algorithm>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "stereo/nn/models/ganet_deep.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/safetensors.h"

namespace stereo::nn::models {
namespace {

constexpr int kMaxDisp = 48;

uint64_t Fnv1a64(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

// The rule of make_ganet_reference.py's draw_parameter, rounded to float32.
void DrawParameters(GanetDeep* net) {
  for (auto& [name, t] : net->NamedParameters()) {
    const Shape& s = t.shape();
    double lo, hi;
    const bool is_weight = name.size() >= 6 && name.compare(name.size() - 6, 6, "weight") == 0;
    if (is_weight && s.size() >= 2) {
      int64_t taps = 1;
      for (size_t i = 2; i < s.size(); ++i) taps *= s[i];
      hi = std::sqrt(6.0 / static_cast<double>(s[0] * taps));
      lo = -hi;
    } else if (is_weight) {
      lo = 0.8;
      hi = 1.2;
    } else {
      lo = -0.1;
      hi = 0.1;
    }
    Rng rng(Fnv1a64(name));
    std::vector<double> v(static_cast<size_t>(t.numel()));
    for (double& x : v) x = static_cast<double>(static_cast<float>(rng.Uniform(lo, hi)));
    t.CopyFrom(Tensor::FromVector(v, s));
  }
}

class GanetParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ref_ = new SafetensorsContent(
        ReadSafetensors(std::string(STEREO_TEST_DATA_DIR) + "/nn/ganet_reference.safetensors"));
  }
  static void TearDownTestSuite() {
    delete ref_;
    ref_ = nullptr;
  }
  static Tensor Get(const std::string& key) {
    auto it = ref_->tensors.find(key);
    if (it == ref_->tensors.end()) throw InvalidArgument("ganet_reference.safetensors lacks " + key);
    return it->second;
  }

  // The official model's weights and BN statistics in a model of the given dtype.
  static std::unique_ptr<GanetDeep> Build(DType dtype) {
    GanetDeepOptions o;
    o.max_disparity = kMaxDisp;
    o.dtype = dtype;
    auto net = std::make_unique<GanetDeep>(o);
    DrawParameters(net.get());
    TensorMap bn;
    for (const auto& [key, t] : ref_->tensors) {
      if (key.rfind("bn.", 0) == 0) bn[key.substr(3)] = t;
    }
    LoadStateDictOptions lo;
    lo.strict = false;
    const LoadStateDictReport report = net->LoadStateDict(bn, lo);
    EXPECT_TRUE(report.unexpected.empty()) << report.ToString();
    EXPECT_TRUE(report.mismatched.empty()) << report.ToString();
    EXPECT_EQ(report.loaded, 2 * 79);  // running_mean and running_var of the 79 BN layers
    return net;
  }

  static SafetensorsContent* ref_;
};
SafetensorsContent* GanetParity::ref_ = nullptr;

struct Agreement {
  double within_001 = 0.0, within_01 = 0.0, max_abs = 0.0;
};

Agreement Compare(const Tensor& ours, const Tensor& ref) {
  EXPECT_EQ(ours.shape(), ref.shape());
  Agreement a;
  int64_t n001 = 0, n01 = 0;
  for (int64_t i = 0; i < ref.numel(); ++i) {
    const double e = std::fabs(ours.Get(i) - ref.Get(i));
    if (!(e <= a.max_abs)) a.max_abs = e;  // NaN propagates
    n001 += e <= 0.01;
    n01 += e <= 0.1;
  }
  a.within_001 = static_cast<double>(n001) / static_cast<double>(ref.numel());
  a.within_01 = static_cast<double>(n01) / static_cast<double>(ref.numel());
  return a;
}

TEST_F(GanetParity, NormalisationMatchesTheOfficialPreprocessing) {
  EXPECT_LE(Compare(GanetNormalize(Get("left_raw").To(DType::kF64)), Get("left")).max_abs, 1e-12);
  EXPECT_LE(Compare(GanetNormalize(Get("right_raw").To(DType::kF64)), Get("right")).max_abs, 1e-12);
}

TEST_F(GanetParity, EvalForwardMatchesTheOfficialModelInFloat64) {
  SetNumThreads(0);
  auto net = Build(DType::kF64);
  net->Eval();
  NoGradGuard guard;
  const GanetOutputs out = net->Forward(Get("left"), Get("right"));
  const Agreement a = Compare(out.disp2, Get("disp2"));
  EXPECT_GE(a.within_001, 0.999) << "max |d| " << a.max_abs;
  EXPECT_LE(a.max_abs, 1e-6);
  // The final cost before LGA (every third plane stored).
  const Tensor cost = out.cost.Reshape({1, kMaxDisp + 1, -1});
  const Tensor ref = Get("cost_every3");
  double worst = 0.0;
  const int64_t plane = cost.size(2);
  for (int64_t d = 0; d < ref.size(1); ++d) {
    for (int64_t i = 0; i < plane; ++i) {
      worst = std::max(worst, std::fabs(cost.Get(3 * d * plane + i) - ref.Get(d * plane + i)));
    }
  }
  EXPECT_LE(worst, 1e-8);
}

TEST_F(GanetParity, Float32ForwardStaysCloseToTheFloat64Reference) {
  SetNumThreads(0);
  auto net = Build(DType::kF32);
  net->Eval();
  NoGradGuard guard;
  const GanetOutputs out = net->Forward(Get("left").To(DType::kF32), Get("right").To(DType::kF32));
  const Agreement a = Compare(out.disp2, Get("disp2"));
  std::printf("float32 vs official float64: %.3f %% within 0.01 px, %.3f %% within 0.1 px, max %.4f px\n",
              100.0 * a.within_001, 100.0 * a.within_01, a.max_abs);
  // The bar (>= 99.9 % within 0.01 px) holds for float32 too on this crop (measured
  // 99.993 %, max 0.011 px); ganet_reference.md section 8 warns it can fail at maxdisp 192.
  EXPECT_GE(a.within_001, 0.999);
  EXPECT_GE(a.within_01, 0.9999);
}

TEST_F(GanetParity, TrainingForwardLossAndGradientsMatchInFloat64) {
  SetNumThreads(0);
  auto net = Build(DType::kF64);
  net->Train();
  const GanetOutputs out = net->Forward(Get("left"), Get("right"));
  EXPECT_LE(Compare(out.disp0, Get("train.disp0")).max_abs, 1e-6);
  EXPECT_LE(Compare(out.disp1, Get("train.disp1")).max_abs, 1e-6);
  EXPECT_LE(Compare(out.disp2, Get("train.disp2")).max_abs, 1e-6);
  const Tensor loss = net->Loss(out, Get("train.target"));
  EXPECT_NEAR(loss.item(), Get("train.loss").item(), 1e-9);
  loss.Backward();
  std::vector<std::pair<std::string, Tensor>> params = net->NamedParameters();
  std::sort(params.begin(), params.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  const Tensor norms = Get("grad_norms");
  ASSERT_EQ(norms.numel(), static_cast<int64_t>(params.size()));
  for (size_t i = 0; i < params.size(); ++i) {
    const Tensor g = params[i].second.grad();
    double sq = 0.0;
    if (g.defined()) for (int64_t j = 0; j < g.numel(); ++j) sq += g.Get(j) * g.Get(j);
    const double expected = norms.Get(static_cast<int64_t>(i));
    EXPECT_NEAR(std::sqrt(sq), expected, 1e-6 * std::max(1.0, expected)) << params[i].first;
    if (ref_->tensors.count("grad." + params[i].first)) {
      const Tensor rg = Get("grad." + params[i].first);
      ASSERT_TRUE(g.defined()) << params[i].first;
      double worst = 0.0, scale = 0.0;
      for (int64_t j = 0; j < rg.numel(); ++j) {
        worst = std::max(worst, std::fabs(g.Get(j) - rg.Get(j)));
        scale = std::max(scale, std::fabs(rg.Get(j)));
      }
      EXPECT_LE(worst, 1e-7 * std::max(1.0, scale)) << params[i].first;
    }
  }
}

}  // namespace
}  // namespace stereo::nn::models
