// GA-Net-deep: the official parameter count and state-dict names, output shapes in eval and
// training, the loss, training on a tiny synthetic pair, preprocessing and bad-input errors.
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "stereo/nn/models/ganet_deep.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/optim.h"

namespace stereo::nn::models {
namespace {

TEST(GanetDeep, ParameterCountMatchesTheOfficialModel) {
  GanetDeep net;
  EXPECT_EQ(net.NumParameters(), kGanetDeepParameters);
  EXPECT_EQ(net.NamedParameters().size(), 242u);
  EXPECT_EQ(net.StateDict().size(), 479u);
  int64_t deconv0b = 0;
  for (const auto& [name, t] : net.NamedParameters()) {
    if (name.rfind("cost_agg.deconv0b.", 0) == 0) deconv0b += t.numel();
  }
  EXPECT_EQ(deconv0b, 6560);
}

// The key list read off the official model (../shared/ganet_state_dict_keys.txt): same names,
// shapes and order.
TEST(GanetDeep, StateDictNamesAndShapesAreTheOfficialOnes) {
  const std::string path = std::string(STEREO_SHARED_DATA_DIR) + "/../ganet_state_dict_keys.txt";
  std::ifstream in(path);
  if (!in) GTEST_SKIP() << path << " is absent";
  std::vector<std::pair<std::string, std::string>> official;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string key, shape;
    std::getline(fields, key, '\t');
    std::getline(fields, shape, '\t');
    official.emplace_back(key, shape);
  }
  GanetDeep net;
  const NamedTensors ours = net.StateDict();
  ASSERT_EQ(ours.size(), official.size());
  for (size_t i = 0; i < ours.size(); ++i) {
    EXPECT_EQ(ours[i].first, official[i].first) << "entry " << i;
    EXPECT_EQ(ShapeString(ours[i].second.shape()), official[i].second) << ours[i].first;
  }
}

Tensor Image(int64_t h, int64_t w, uint64_t seed) {
  Rng rng(seed);
  return Tensor::Randn({1, 3, h, w}, &rng);
}

TEST(GanetDeep, OutputShapesInEvalAndTraining) {
  SetNumThreads(0);
  GanetDeepOptions o;
  o.max_disparity = 24;
  GanetDeep net(o);
  const Tensor l = Image(48, 96, 1), r = Image(48, 96, 2);
  net.Eval();
  {
    NoGradGuard guard;
    const GanetOutputs out = net.Forward(l, r);
    EXPECT_FALSE(out.disp0.defined());
    EXPECT_FALSE(out.disp1.defined());
    EXPECT_EQ(out.disp2.shape(), (Shape{1, 48, 96}));
    EXPECT_EQ(out.cost.shape(), (Shape{1, 25, 48, 96}));
    for (int64_t i = 0; i < out.disp2.numel(); ++i) ASSERT_TRUE(std::isfinite(out.disp2.Get(i)));
  }
  net.Train();
  const GanetOutputs out = net.Forward(l, r);
  ASSERT_TRUE(out.disp0.defined() && out.disp1.defined());
  EXPECT_EQ(out.disp0.shape(), (Shape{1, 48, 96}));
  EXPECT_EQ(out.disp1.shape(), (Shape{1, 48, 96}));
  // The softmin heads regress inside [0, maxdisp].
  for (int64_t i = 0; i < out.disp0.numel(); ++i) {
    ASSERT_GE(out.disp0.Get(i), 0.0);
    ASSERT_LE(out.disp0.Get(i), 24.0);
  }
}

TEST(GanetDeep, TrainsOnATinySyntheticPair) {
  // A textured left image and its copy shifted by 4 px: constant disparity 4.
  SetNumThreads(0);
  GanetDeepOptions o;
  o.max_disparity = 12;
  GanetDeep net(o);
  Rng rng(3);
  const int64_t h = 48, w = 96, shift = 4;
  Tensor wide = Tensor::Randn({1, 3, h, w + shift}, &rng);
  const Tensor left = wide.Narrow(3, shift, w).Clone().Detach();
  const Tensor right = wide.Narrow(3, 0, w).Clone().Detach();
  Tensor gt = Tensor::Full({1, h, w}, static_cast<double>(shift));
  AdamOptions ao;
  ao.lr = 1e-3;
  Adam adam({{net.Parameters()}}, ao);
  net.Train();
  double first = 0.0, last = 0.0;
  for (int step = 0; step < 6; ++step) {
    adam.ZeroGrad();
    const Tensor loss = net.Loss(net.Forward(left, right), gt);
    loss.Backward();
    adam.Step();
    if (step == 0) first = loss.item();
    last = loss.item();
  }
  EXPECT_TRUE(std::isfinite(last));
  std::printf("tiny overfit: loss %.4f -> %.4f in 6 Adam steps\n", first, last);
  EXPECT_LT(last, 0.25 * first) << "first " << first << ", last " << last;
}

// The LaC hook: extra per-view features widen the volume (and cost_agg.conv_start) and change the output.
TEST(GanetDeep, ExtraVolumeChannelsEnterTheCostVolume) {
  SetNumThreads(0);
  GanetDeepOptions o;
  o.max_disparity = 12;
  o.extra_volume_channels = 4;
  GanetDeep net(o);
  EXPECT_EQ(net.StateDictMap().at("cost_agg.conv_start.conv.weight").shape(), (Shape{32, 72, 3, 3, 3}));
  net.Eval();
  NoGradGuard guard;
  Rng rng(9);
  const Tensor l = Image(48, 96, 1), r = Image(48, 96, 2);
  const Tensor el = Tensor::Randn({1, 4, 16, 32}, &rng), er = Tensor::Randn({1, 4, 16, 32}, &rng);
  const Tensor a = net.Forward(l, r, el, er).disp2;
  const Tensor b = net.Forward(l, r, el, Tensor::Zeros({1, 4, 16, 32})).disp2;
  double diff = 0.0;
  for (int64_t i = 0; i < a.numel(); ++i) diff = std::max(diff, std::fabs(a.Get(i) - b.Get(i)));
  EXPECT_GT(diff, 1e-4);
  EXPECT_THROW(net.Forward(l, r), InvalidArgument);
  EXPECT_THROW(net.Forward(l, r, el, Tensor::Zeros({1, 4, 16, 16})), InvalidArgument);
}

TEST(GanetDeep, NormalisesPerImageAndPadsBottomRight) {
  Tensor img = Tensor::Zeros({1, 3, 2, 3});
  for (int64_t i = 0; i < 18; ++i) img.data<float>()[i] = static_cast<float>(i % 6) * (1.0f + i / 6);
  const Tensor n = GanetNormalize(img);
  for (int c = 0; c < 3; ++c) {
    double mean = 0.0, sq = 0.0;
    for (int i = 0; i < 6; ++i) {
      mean += n.Get(c * 6 + i);
      sq += n.Get(c * 6 + i) * n.Get(c * 6 + i);
    }
    EXPECT_NEAR(mean / 6, 0.0, 1e-6);
    EXPECT_NEAR(sq / 6, 1.0, 1e-5);
  }
  int64_t top = -1, left = -1;
  const Tensor padded = GanetPadToMultiple(n, 48, &top, &left);
  EXPECT_EQ(padded.shape(), (Shape{1, 3, 48, 48}));
  EXPECT_EQ(top, 46);
  EXPECT_EQ(left, 45);
  EXPECT_EQ(padded.Get(0), 0.0);
  EXPECT_EQ(padded.Get(46 * 48 + 45), n.Get(0));
}

TEST(GanetDeep, BadInputsThrowClearErrors) {
  GanetDeepOptions bad;
  bad.max_disparity = 100;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("multiple of 12"), std::string::npos) << error;
  EXPECT_THROW(GanetDeep{bad}, InvalidArgument);
  GanetDeepOptions o;
  o.max_disparity = 12;
  GanetDeep net(o);
  try {
    net.Forward(Image(50, 96, 1), Image(50, 96, 2));
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("multiple of 48"), std::string::npos) << e.what();
  }
  EXPECT_THROW(net.Forward(Image(48, 96, 1), Image(48, 48, 2)), InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn::models
