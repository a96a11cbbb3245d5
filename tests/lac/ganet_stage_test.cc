// ganet_deep / lac_ganet as pipeline stages: the stage's disparity is the model's own on the
// official preprocessing (per-image normalisation, bottom-right zero canvas of multiples of 48,
// crop back), clear errors for missing / mismatching weights, official "module." keys, presets.
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/spec.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/frame_bridge.h"
#include "stereo/nn/stages/ganet_stage.h"
#include "stereo/stages/builtin.h"
#include "random_rgb_image.h"

namespace stereo::nn {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("stereo_ganet_stage_" + std::to_string(::getpid()) + "_" + name)).string();
}

using testing::RandomRgbImage;

// Saves a small random model of `options` (maxdisp 12) and points the options at it.
template <typename O>
O SmallModel(O options, const std::string& path) {
  options.max_disparity = 12;
  options.weights = path;
  models::LacGanet(options.ToModelOptions()).SaveSafetensors(path);
  return options;
}

template <typename O>
void ExpectStageIsTheModel(O options, const std::string& name) {
  const std::string path = TempPath(name + ".safetensors");
  options = SmallModel(options, path);
  GanetStage stage(options);
  EXPECT_EQ(stage.name(), name);
  StereoFrame frame;
  frame.left = RandomRgbImage(37, 21, 1);
  frame.right = RandomRgbImage(37, 21, 2);
  stage.Run(Context{}, &frame);
  ASSERT_EQ(frame.disparity.width(), 37);
  ASSERT_EQ(frame.disparity.height(), 21);

  models::LacGanet net(options.ToModelOptions());
  LoadGanetWeights(path, name, &net);
  net.Eval();
  NoGradGuard no_grad;
  // The canvas by hand: 48 x 48 zeros with the normalised image in its bottom-right corner.
  auto canvas = [](const Image& image) {
    const Tensor n = models::GanetNormalize(ImageToNetworkInput(image));
    Tensor c = Tensor::Zeros({1, 3, 48, 48});
    for (int ch = 0; ch < 3; ++ch)
      for (int y = 0; y < 21; ++y)
        for (int x = 0; x < 37; ++x) c.data<float>()[(ch * 48 + 27 + y) * 48 + 11 + x] = n.data<float>()[(ch * 21 + y) * 37 + x];
    return c;
  };
  const Tensor expected = net.Run(canvas(frame.left), canvas(frame.right)).disparity;
  double worst = 0.0;
  for (int y = 0; y < 21; ++y)
    for (int x = 0; x < 37; ++x) {
      worst = std::max(worst, std::fabs(frame.disparity.at(y, x) - expected.Get((27 + y) * 48 + 11 + x)));
      const float c = frame.disparity.confidence.at<float>(y, x);
      ASSERT_TRUE(c >= 0.0f && c <= 1.0f) << c;
    }
  EXPECT_EQ(worst, 0.0);
  std::filesystem::remove(path);
}

TEST(GanetStage, GanetDeepWritesTheModelsDisparityOnAnOddSizedPair) {
  ExpectStageIsTheModel(GanetDeepStageOptions{}, "ganet_deep");
}

TEST(GanetStage, LacGanetWritesTheModelsDisparityOnAnOddSizedPair) {
  ExpectStageIsTheModel(LacGanetStageOptions{}, "lac_ganet");
}

TEST(GanetStage, CostOptionWritesTheCsrDistribution) {
  const std::string path = TempPath("cost.safetensors");
  LacGanetStageOptions o = SmallModel(LacGanetStageOptions{}, path);
  o.cost = true;
  GanetStage stage(o);
  StereoFrame frame;
  frame.left = RandomRgbImage(40, 20, 3);
  frame.right = RandomRgbImage(40, 20, 4);
  stage.Run(Context{}, &frame);
  ASSERT_EQ(frame.cost.num_disparities(), 13);
  double sum = 0;
  for (int k = 0; k < 13; ++k) sum += frame.cost.Get(5, 7, k);
  EXPECT_NEAR(sum, 1.0, 1e-5);
  std::filesystem::remove(path);
}

TEST(GanetStage, MissingAndMismatchingWeightsAreNamed) {
  GanetStage unloaded{LacGanetStageOptions{}};
  StereoFrame frame;
  frame.left = RandomRgbImage(32, 16, 5);
  frame.right = RandomRgbImage(32, 16, 6);
  try {
    unloaded.Run(Context{}, &frame);
    FAIL() << "expected an error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("stage 'lac_ganet' needs weights"), std::string::npos) << e.what();
  }
  // GANet-deep weights do not fit lac_ganet: the LGA heads are unexpected, LSP / CSR missing.
  const std::string path = TempPath("deep.safetensors");
  GanetDeepStageOptions deep = SmallModel(GanetDeepStageOptions{}, path);
  LacGanetStageOptions lac;
  lac.max_disparity = 12;
  lac.weights = path;
  GanetStage stage(lac);
  try {
    stage.Run(Context{}, &frame);
    FAIL() << "expected an error";
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find("cost_agg.conv_start.conv.weight"), std::string::npos) << m;
    EXPECT_NE(m.find("guidance.weight_lg1"), std::string::npos) << m;
  }
  // Official checkpoints carry DataParallel's "module." prefix and may lack the BN counters.
  SafetensorsContent content = ReadSafetensors(path);
  TensorMap renamed;
  for (const auto& [key, t] : content.tensors) {
    if (key.find("num_batches_tracked") == std::string::npos) renamed["module." + key] = t;
  }
  const std::string official = TempPath("official.safetensors");
  WriteSafetensors(official, renamed);
  deep.weights = official;
  GanetStage from_official(deep);
  EXPECT_NO_THROW(from_official.Run(Context{}, &frame));
  std::filesystem::remove(path);
  std::filesystem::remove(official);
}

// The determinism suite (tests/reliability) covers the presets at maxdisp 192 but skips any that
// takes over 5 s on a loaded machine; this checks both networks at maxdisp 12 always.
TEST(GanetStage, OutputsAreBitIdenticalForOneAndTwoThreads) {
  for (const bool lac : {false, true}) {
    const std::string path = TempPath(lac ? "threads_lac.safetensors" : "threads_deep.safetensors");
    std::unique_ptr<GanetStage> stage;
    if (lac) stage = std::make_unique<GanetStage>(SmallModel(LacGanetStageOptions{}, path));
    else stage = std::make_unique<GanetStage>(SmallModel(GanetDeepStageOptions{}, path));
    StereoFrame frames[2];
    for (int t = 0; t < 2; ++t) {
      frames[t].left = RandomRgbImage(50, 30, 11);
      frames[t].right = RandomRgbImage(50, 30, 12);
      SetNumThreads(t + 1);  // what Pipeline::Run does with Context::num_threads
      stage->Run(Context{}, &frames[t]);
    }
    const cv::Mat& a = frames[0].disparity.values;
    const cv::Mat& b = frames[1].disparity.values;
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::memcmp(a.data, b.data, a.total() * a.elemSize()), 0) << stage->name();
    const cv::Mat& ca = frames[0].disparity.confidence;
    const cv::Mat& cb = frames[1].disparity.confidence;
    EXPECT_EQ(std::memcmp(ca.data, cb.data, ca.total() * ca.elemSize()), 0) << stage->name();
    std::filesystem::remove(path);
  }
  SetNumThreads(0);
}

TEST(GanetStage, PresetsAndSpecsBuildWithoutAllocatingTheNetwork) {
  RegisterBuiltinStages();
  ASSERT_NE(PresetRegistry::Global().Find("ganet_deep"), nullptr);
  ASSERT_NE(PresetRegistry::Global().Find("lac_ganet"), nullptr);
  for (const char* spec : {"ganet_deep", "lac_ganet", "lac_ganet(lsp=none)", "ganet_deep(lsp=full,refine=csr,n=4)",
                           "lac_ganet(refine=none,unimodal=false,maxdisp=96)", "lac_ganet(sga_backward=official)"}) {
    EXPECT_NO_THROW(BuildPipeline(ResolvePipelineSpec(spec), StageRegistry::Global())) << spec;
  }
  EXPECT_THROW(BuildPipeline(ParsePipelineSpec("lac_ganet(maxdisp=100)"), StageRegistry::Global()), InvalidArgument);
  EXPECT_THROW(BuildPipeline(ParsePipelineSpec("ganet_deep(refine=dsr)"), StageRegistry::Global()), InvalidArgument);
  EXPECT_EQ(CanonicalGanetSpec("ganet_deep", GanetDeepStageOptions{}),
            "ganet_deep(lsp=none,refine=none,n=2,unimodal=false,maxdisp=192,lsp_window=3,dilations=\"1,2,4,8\","
            "lsp_channels=4,lsp_fused=16,sga_backward=exact)");
}

}  // namespace
}  // namespace stereo::nn
