// learned_cost: the cost formula against a naive double-precision reference on odd sizes, the
// training volume (CosineVolume) against the stage's volume, thread-count independence, the
// patch hinge loss against a naive evaluation and its gradient by finite differences, options
// and weight-loading errors, and the embedded weights in the `hybrid` preset.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/models/learned_cost_loss.h"
#include "stereo/nn/models/learned_cost_net.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/stages/frame_bridge.h"
#include "stereo/nn/stages/learned_cost_stage.h"
#include "stereo/stages/builtin.h"
#include "../lac/random_rgb_image.h"

namespace stereo::nn {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("stereo_learned_cost_" + std::to_string(::getpid()) + "_" + name)).string();
}

using testing::RandomRgbImage;

// A random pair with the disparity range [0, max_disparity).
StereoFrame RandomFrame(int w, int h, uint64_t seed, int max_disparity) {
  StereoFrame frame;
  frame.left = RandomRgbImage(w, h, seed);
  frame.right = RandomRgbImage(w, h, seed + 1);
  frame.min_disparity = 0;
  frame.max_disparity = max_disparity;
  return frame;
}

// A small random network (3 layers, 8 channels, LSP at 1 and 3) saved to a file, and the options that load it.
LearnedCostOptions SmallModel(const std::string& path) {
  LearnedCostOptions o;
  o.layers = 3;
  o.channels = 8;
  o.dilations = "1,3";
  o.weights = path;
  Rng rng(11);
  models::LearnedCostNet net(o.ToModelOptions(), &rng);
  net.SaveSafetensors(path);
  return o;
}

TEST(LearnedCost, VolumeMatchesNaiveCosineDistanceOnOddSizes) {
  const LearnedCostOptions o = SmallModel(TempPath("naive.safetensors"));
  auto net = LoadLearnedCostNet(o);
  const Image left = RandomRgbImage(37, 23, 1), right = RandomRgbImage(37, 23, 2);
  CostVolume cost;
  LearnedCostVolume(Context{}, ComputeLearnedDescriptors(*net, left), ComputeLearnedDescriptors(*net, right), -3, 11,
                    &cost);
  NoGradGuard no_grad;
  const Tensor dl = net->Forward(ImageToNetworkInput(left)), dr = net->Forward(ImageToNetworkInput(right));
  const int64_t c = dl.size(1), h = dl.size(2), w = dl.size(3);
  ASSERT_EQ(c, 8 + 16);
  ASSERT_EQ(cost.width(), 37);
  ASSERT_EQ(cost.height(), 23);
  ASSERT_EQ(cost.min_disparity(), -3);
  ASSERT_EQ(cost.num_disparities(), 11);
  EXPECT_EQ(cost.polarity(), Polarity::kCost);
  EXPECT_EQ(cost.cost_bound(), 2.0);
  const float* a = dl.data<float>();
  const float* b = dr.data<float>();
  double worst_error = 0;
  int outside = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double norm = 0;
      for (int64_t k = 0; k < c; ++k) norm += double(a[(k * h + y) * w + x]) * a[(k * h + y) * w + x];
      ASSERT_NEAR(norm, 1.0, 1e-5) << "descriptors are unit vectors";
      for (int k = 0; k < 11; ++k) {
        const int xr = x - (-3 + k);
        const float got = cost.at<float>(y, x, k);
        if (xr < 0 || xr >= w) {
          EXPECT_EQ(got, static_cast<float>(cost.WorstValue()));
          ++outside;
          continue;
        }
        double dot = 0;
        for (int64_t ch = 0; ch < c; ++ch) dot += double(a[(ch * h + y) * w + x]) * b[(ch * h + y) * w + xr];
        worst_error = std::max(worst_error, std::fabs((1.0 - dot) - got));
      }
    }
  EXPECT_LT(worst_error, 2e-6);
  // Disparity d leaves |d| columns without a match: (3 + 2 + 1) + (1 + ... + 7) = 34 per row.
  EXPECT_EQ(outside, 23 * 34);
}

// census_weight mixes a Census into the volume: cost = (1 - cos) + w * Hamming / bits; the
// references are the pure learned volume and the census module's own Hamming volume.
TEST(LearnedCost, CensusMixAddsWeightedNormalisedHamming) {
  LearnedCostOptions o = SmallModel(TempPath("census_mix.safetensors"));
  StereoFrame pure = RandomFrame(33, 21, 8, 10), mixed = RandomFrame(33, 21, 8, 10);
  LearnedCostStage(o).Run(Context{}, &pure);
  o.census_weight = 2.5f;
  o.census_w = 7;
  o.census_h = 5;
  LearnedCostStage(o).Run(Context{}, &mixed);
  CostVolume hamming;
  {
    census::CensusDescriptors lc, rc;
    census::CensusTransform(Context{}, pure.left.Gray(), 7, 5, &lc);
    census::CensusTransform(Context{}, pure.right.Gray(), 7, 5, &rc);
    ASSERT_EQ(lc.num_bits, 34);
    census::HammingCostVolume(Context{}, lc, rc, 0, 10, &hamming);
  }
  EXPECT_EQ(mixed.cost.cost_bound(), 2.0 + 2.5);
  int compared = 0;
  for (int y = 0; y < 21; ++y)
    for (int x = 0; x < 33; ++x)
      for (int k = 0; k < 10; ++k) {
        const float p = pure.cost.at<float>(y, x, k), m = mixed.cost.at<float>(y, x, k);
        if (x - k < 0) {
          EXPECT_EQ(m, static_cast<float>(mixed.cost.WorstValue()));
          continue;
        }
        const float expected = p + 2.5f / 34.0f * static_cast<float>(hamming.at<uint8_t>(y, x, k));
        ASSERT_NEAR(m, expected, 1e-6) << y << " " << x << " " << k;
        compared += hamming.at<uint8_t>(y, x, k) > 0;
      }
  EXPECT_GT(compared, 1000);  // the Census part is not all zero
  o.census_w = 1;
  o.census_h = 1;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("1x1"), std::string::npos) << error;
}

TEST(LearnedCost, TrainingVolumeIsOneMinusTheStageVolume) {
  const LearnedCostOptions o = SmallModel(TempPath("train_volume.safetensors"));
  auto net = LoadLearnedCostNet(o);
  const Image left = RandomRgbImage(29, 17, 3), right = RandomRgbImage(29, 17, 4);
  CostVolume cost;
  LearnedCostVolume(Context{}, ComputeLearnedDescriptors(*net, left), ComputeLearnedDescriptors(*net, right), 0, 9,
                    &cost);
  NoGradGuard no_grad;
  const Tensor s = models::CosineVolume(net->Forward(ImageToNetworkInput(left)),
                                        net->Forward(ImageToNetworkInput(right)), 9);  // 1 x 9 x 17 x 29
  double worst = 0;
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 29; ++x)
      for (int k = 0; k <= std::min(8, x); ++k) {
        worst = std::max(worst, std::fabs(1.0 - s.Get((k * 17 + y) * 29 + x) - cost.at<float>(y, x, k)));
      }
  EXPECT_LT(worst, 1e-5);
}

TEST(LearnedCost, StageOutputDoesNotDependOnTheThreadCount) {
  const LearnedCostOptions o = SmallModel(TempPath("threads.safetensors"));
  std::vector<std::vector<char>> volumes;
  for (int threads : {1, 2, 3}) {
    SetNumThreads(threads);
    LearnedCostStage stage(o);
    StereoFrame frame = RandomFrame(41, 27, 5, 13);
    stage.Run(Context{}, &frame);
    const char* p = static_cast<const char*>(static_cast<const void*>(frame.cost.data<float>()));
    volumes.emplace_back(p, p + frame.cost.num_elements() * sizeof(float));
  }
  SetNumThreads(-1);
  EXPECT_EQ(volumes[0], volumes[1]);
  EXPECT_EQ(volumes[0], volumes[2]);
}

TEST(LearnedCost, OptionsAndWeightErrorsNameTheProblem) {
  std::string error;
  LearnedCostOptions o;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.layers = 1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("layers"), std::string::npos) << error;
  o = LearnedCostOptions();
  o.dilations = "1,x";
  EXPECT_FALSE(o.IsValid(&error));
  o = LearnedCostOptions();
  o.dilations = "none";
  EXPECT_TRUE(o.IsValid(&error)) << error;
  // Weights of another architecture: the message names the stage and the mismatched key.
  LearnedCostOptions small = SmallModel(TempPath("mismatch.safetensors"));
  small.channels = 16;
  try {
    LoadLearnedCostNet(small);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("learned_cost"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("conv0.weight"), std::string::npos) << e.what();
  }
  small.weights = TempPath("missing.safetensors");
  EXPECT_THROW(LoadLearnedCostNet(small), IoError);
}

// The loss on a hand-made 1 x 6 x 1 x 8 volume against a naive evaluation of its definition.
TEST(PatchHingeLoss, MatchesNaiveEvaluation) {
  const int d = 6, w = 8;
  Rng rng(5);
  const Tensor s = Tensor::Rand({1, d, 1, w}, -1.0, 1.0, &rng);
  const std::vector<float> gt{0.0f, 0.5f, 1.25f, 1.0f, 2.75f, 5.5f, 2.0f, 3.5f};
  const models::PatchHingeLoss loss = models::ComputePatchHingeLoss(s, Tensor::FromVector(gt, {1, 1, w}), 0.3);
  double hard_sum = 0;
  int examples = 0;
  for (int x = 0; x < w; ++x) {
    const float g = gt[x];
    if (!(g > 0) || !(g < d - 1)) continue;
    const int f = static_cast<int>(std::floor(g));
    if (x - f - 1 < 0) continue;
    const double a = g - f;
    const double pos = (1 - a) * s.Get(f * w + x) + a * s.Get((f + 1) * w + x);
    double hard = -1e9;
    for (int k = 0; k <= std::min(d - 1, x); ++k) {
      if (std::fabs(k - g) >= 2) hard = std::max(hard, s.Get(k * w + x));
    }
    if (hard == -1e9) continue;
    hard_sum += std::max(0.0, 0.3 + hard - pos);
    ++examples;
  }
  // Out: x = 0 (unknown), x = 1 and 2 (no bin 2 away from g inside the image), x = 5 (g >= D - 1).
  EXPECT_EQ(loss.examples, examples);
  EXPECT_EQ(examples, 4);
  EXPECT_NEAR(loss.hard, hard_sum / examples, 1e-6);
  EXPECT_NEAR(loss.total.item(), 0.5 * (loss.hard + loss.random), 1e-6);
  EXPECT_GE(loss.random, 0.0);
}

TEST(PatchHingeLoss, GradientMatchesCentralDifferencesInDouble) {
  Rng rng(9);
  const Tensor s = Tensor::Rand({2, 7, 3, 9}, -1.0, 1.0, &rng, DType::kF64).set_requires_grad(true);
  std::vector<float> gt(2 * 3 * 9);
  for (size_t i = 0; i < gt.size(); ++i) gt[i] = static_cast<float>(0.5 + 5.0 * rng.Uniform());
  const Tensor g = Tensor::FromVector(gt, {2, 3, 9});
  const GradCheckResult r = CheckGradients(
      [&](const std::vector<Tensor>& in) { return models::ComputePatchHingeLoss(in[0], g, 0.2).total; }, {s});
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_GT(r.checked, 100);
}

TEST(LearnedCost, SimilarityWtaPicksTheBestBinInsideTheImage) {
  std::vector<float> v(3 * 1 * 4, 0.0f);
  // Pixel x = 1 prefers bin 2, which is outside (x - 2 < 0): it must take the best of bins 0..1.
  v[0 * 4 + 1] = 0.1f;
  v[1 * 4 + 1] = 0.4f;
  v[2 * 4 + 1] = 0.9f;
  v[2 * 4 + 3] = 0.5f;
  const Tensor disp = models::SimilarityWta(Tensor::FromVector(v, {1, 3, 1, 4}));
  EXPECT_EQ(disp.Get(1), 1.0);
  EXPECT_EQ(disp.Get(3), 2.0);
  EXPECT_EQ(disp.Get(0), 0.0);
}

// The weights compiled into the library are the committed file, byte for byte, and the `hybrid`
// preset runs from them with no weights option.
TEST(LearnedCost, EmbeddedWeightsAreTheCommittedFileAndDriveTheHybridPreset) {
  const std::string file = std::string(STEREO_SOURCE_DIR) + "/nets/stages/weights/learned_cost.safetensors";
  if (!std::filesystem::exists(file)) GTEST_SKIP() << "no " << file;
  ASSERT_FALSE(EmbeddedLearnedCostWeights().empty());
  ASSERT_EQ(EmbeddedLearnedCostWeights().size(), std::filesystem::file_size(file));
  StereoFrame embedded = RandomFrame(45, 31, 7, 12), from_file = RandomFrame(45, 31, 7, 12);
  LearnedCostStage(LearnedCostOptions()).Run(Context{}, &embedded);
  LearnedCostOptions with_file;
  with_file.weights = file;
  LearnedCostStage(with_file).Run(Context{}, &from_file);
  ASSERT_EQ(embedded.cost.num_elements(), from_file.cost.num_elements());
  EXPECT_EQ(0, std::memcmp(embedded.cost.data<float>(), from_file.cost.data<float>(),
                           embedded.cost.num_elements() * sizeof(float)));

  RegisterBuiltinStages();
  Pipeline hybrid = BuildPipeline(ResolvePipelineSpec("hybrid"), StageRegistry::Global());
  StereoFrame frame = RandomFrame(45, 31, 7, 12);
  hybrid.Run(Context{}, &frame);
  EXPECT_EQ(frame.disparity.width(), 45);
  EXPECT_EQ(frame.disparity.height(), 31);
}

}  // namespace
}  // namespace stereo::nn
