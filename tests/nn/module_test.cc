#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/nn/layers.h"
#include "stereo/nn/module.h"

namespace stereo::nn {
namespace {

// GwcNet's convbn: Sequential(Conv2d(no bias), BatchNorm2d).
std::shared_ptr<Sequential> ConvBn(int in, int out, int stride, Rng* rng) {
  auto s = std::make_shared<Sequential>();
  Conv2dOptions c;
  c.in_channels = in;
  c.out_channels = out;
  c.stride = {stride, stride};
  c.padding = {1, 1};
  c.bias = false;
  s->Add(std::make_shared<layers::Conv2d>(c, rng));
  BatchNormOptions b;
  b.num_features = out;
  s->Add(std::make_shared<layers::BatchNorm2d>(b));
  return s;
}

class FeatureExtraction : public Module {
 public:
  explicit FeatureExtraction(Rng* rng) {
    auto first = std::make_shared<Sequential>();
    first->Add(ConvBn(3, 32, 2, rng));
    first->Add(std::make_shared<layers::ReLU>());
    first->Add(ConvBn(32, 32, 1, rng));
    first->Add(std::make_shared<layers::ReLU>());
    first->Add(ConvBn(32, 32, 1, rng));
    first->Add(std::make_shared<layers::ReLU>());
    firstconv_ = RegisterModule("firstconv", first);
  }
  Tensor Forward(const Tensor& x) override { return firstconv_->Forward(x); }

 private:
  std::shared_ptr<Sequential> firstconv_;
};

class Net : public Module {
 public:
  explicit Net(Rng* rng) { RegisterModule("feature_extraction", std::make_shared<FeatureExtraction>(rng)); }
  Tensor Forward(const Tensor& x) override { return Child("feature_extraction")->Forward(x); }
};

std::string Dtype(const Tensor& t) { return t.dtype() == DType::kI64 ? "int64" : "float32"; }

TEST(Module, DottedNamesMatchTheOfficialLacStateDict) {
  Rng rng(1);
  Net net(&rng);
  const NamedTensors state = net.StateDict();
  ASSERT_EQ(state.size(), 18u);
  EXPECT_EQ(state[0].first, "feature_extraction.firstconv.0.0.weight");
  EXPECT_EQ(state[5].first, "feature_extraction.firstconv.0.1.num_batches_tracked");
  EXPECT_EQ(net.NumParameters(), 19488);  // the file's firstconv parameter count
  const std::string path = std::string(STEREO_SHARED_DATA_DIR) + "/../lac_state_dict_keys.txt";
  std::ifstream in(path);
  if (!in) GTEST_SKIP() << "no " << path;
  std::map<std::string, std::pair<std::string, std::string>> official;  // key -> (shape, dtype)
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string key, shape, dtype;
    std::getline(fields, key, '\t');
    std::getline(fields, shape, '\t');
    std::getline(fields, dtype, '\t');
    official[key] = {shape, dtype};
  }
  for (const auto& [key, t] : state) {
    ASSERT_TRUE(official.count(key)) << key;
    std::string shape = "[";
    for (size_t i = 0; i < t.shape().size(); ++i) shape += (i ? ", " : "") + std::to_string(t.shape()[i]);
    shape += "]";
    EXPECT_EQ(official[key].first, shape) << key;
    EXPECT_EQ(official[key].second, Dtype(t)) << key;
  }
}

TEST(Module, StateDictRoundTripThroughSafetensorsWithPrefix) {
  Rng r1(1), r2(2);
  Net a(&r1), b(&r2);
  const std::string path = ::testing::TempDir() + "/nn_module.safetensors";
  TensorMap prefixed;
  for (const auto& [k, t] : a.StateDict()) prefixed["module." + k] = t;
  WriteSafetensors(path, prefixed);
  LoadStateDictOptions o;
  o.strip_prefix = "module.";
  const LoadStateDictReport report = b.LoadSafetensors(path, o);
  EXPECT_TRUE(report.ok()) << report.ToString();
  EXPECT_EQ(report.loaded, 18);
  const auto sa = a.StateDict(), sb = b.StateDict();
  for (size_t i = 0; i < sa.size(); ++i) EXPECT_EQ(sa[i].second.ToDoubleVector(), sb[i].second.ToDoubleVector());
}

TEST(Module, LoadListsEveryBadKeyByName) {
  Rng rng(1);
  Net net(&rng);
  TensorMap state = net.StateDictMap();
  state.erase("feature_extraction.firstconv.2.1.running_var");
  state["feature_extraction.extra.weight"] = Tensor::Zeros({1});
  state["feature_extraction.firstconv.4.0.weight"] = Tensor::Zeros({32, 32, 3, 5});
  try {
    net.LoadStateDict(state);
    FAIL();
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("missing keys (1): feature_extraction.firstconv.2.1.running_var"), std::string::npos) << m;
    EXPECT_NE(m.find("unexpected keys (1): feature_extraction.extra.weight"), std::string::npos) << m;
    EXPECT_NE(m.find("feature_extraction.firstconv.4.0.weight: file [32, 32, 3, 5] F32 vs module [32, 32, 3, 3]"),
              std::string::npos)
        << m;
  }
  // Non-strict: missing/unexpected are reported, not thrown.
  state["feature_extraction.firstconv.4.0.weight"] = Tensor::Zeros({32, 32, 3, 3});
  LoadStateDictOptions o;
  o.strict = false;
  const LoadStateDictReport r = net.LoadStateDict(state, o);
  EXPECT_EQ(r.missing.size(), 1u);
  EXPECT_EQ(r.unexpected.size(), 1u);
  EXPECT_EQ(r.loaded, 17);
}

TEST(Module, BatchNormRunningStatsFollowPyTorch) {
  BatchNormOptions o;
  o.num_features = 2;
  layers::BatchNorm2d bn(o);
  // Channel 0 holds 1..6, channel 1 holds 2 * (1..6); N = 1, H = 2, W = 3.
  std::vector<float> v;
  for (int c = 0; c < 2; ++c)
    for (int i = 1; i <= 6; ++i) v.push_back(static_cast<float>((c + 1) * i));
  Tensor x = Tensor::FromVector(v, {1, 2, 2, 3});
  Tensor y = bn.Forward(x);
  const TensorMap s = bn.StateDictMap();
  EXPECT_NEAR(s.at("running_mean").Get(0), 0.1 * 3.5, 1e-6);
  EXPECT_NEAR(s.at("running_var").Get(0), 0.9 + 0.1 * 3.5, 1e-6);  // unbiased var of 1..6 = 3.5
  EXPECT_NEAR(s.at("running_var").Get(1), 0.9 + 0.1 * 14.0, 1e-5);
  EXPECT_EQ(s.at("num_batches_tracked").data<int64_t>()[0], 1);
  // Training output: (x - 3.5) / sqrt(35/12 + eps).
  EXPECT_NEAR(y.Get(0), (1 - 3.5) / std::sqrt(35.0 / 12 + 1e-5), 1e-5);
  bn.Eval();
  Tensor z = bn.Forward(x);
  EXPECT_NEAR(z.Get(0), (1 - 0.35) / std::sqrt(1.25 + 1e-5), 1e-5);
  EXPECT_EQ(s.at("num_batches_tracked").data<int64_t>()[0], 1);  // eval does not count
  EXPECT_THROW(bn.Forward(Tensor::Zeros({1, 2, 3})), InvalidArgument);
}

TEST(Module, TrainEvalRecursesAndOptionsAreValidated) {
  Rng rng(1);
  Net net(&rng);
  net.Eval();
  EXPECT_FALSE(net.Child("feature_extraction")->training());
  net.Train();
  EXPECT_TRUE(net.Child("feature_extraction")->training());
  Conv2dOptions bad;
  bad.in_channels = 3;
  bad.groups = 2;
  EXPECT_THROW(layers::Conv2d(bad, &rng), InvalidArgument);
  EXPECT_THROW(Module().Forward(Tensor::Zeros({1})), InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn
