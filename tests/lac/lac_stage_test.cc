// The network as a pipeline stage: lazy construction, weights as a stage option filled by
// --weights (ApplyWeightsOption), clear errors for missing / mismatching weights, the frame
// bridge, and that the stage's disparity is the model's own Infer on the same images.
#include <algorithm>
#include <filesystem>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/spec.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/frame_bridge.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/nn/stages/register.h"
#include "stereo/stages/builtin.h"
#include "random_rgb_image.h"

namespace stereo::nn {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("stereo_lac_stage_" + std::to_string(::getpid()) + "_" + name)).string();
}

// A small random model (maxdisp 16) saved with official names, and the options that load it.
LacGwcNetStageOptions SmallModel(models::RefineMode refine, const std::string& path) {
  LacGwcNetStageOptions o;
  o.max_disparity = 16;
  o.refine = refine;
  o.weights = path;
  Rng rng(3);
  models::LacGwcNet net(o.ToModelOptions(), &rng);
  net.SaveSafetensors(path);
  return o;
}

using testing::RandomRgbImage;

TEST(LacGwcNetStage, WritesTheModelsDisparityOnAnOddSizedPair) {
  const std::string path = TempPath("csr.safetensors");
  LacGwcNetStageOptions o = SmallModel(models::RefineMode::kCsr, path);
  LacGwcNetStage stage(o);
  StereoFrame frame;
  frame.left = RandomRgbImage(37, 21, 1);
  frame.right = RandomRgbImage(37, 21, 2);
  stage.Run(Context{}, &frame);
  ASSERT_EQ(frame.disparity.width(), 37);
  ASSERT_EQ(frame.disparity.height(), 21);
  ASSERT_EQ(frame.disparity.confidence.size(), frame.disparity.values.size());

  Rng rng(0);
  models::LacGwcNet net(o.ToModelOptions(), &rng);
  LoadLacWeights(path, &net);
  net.Eval();
  NoGradGuard no_grad;
  Tensor expected = net.Infer(ImageToNetworkInput(frame.left), ImageToNetworkInput(frame.right));
  double worst = 0;
  for (int y = 0; y < 21; ++y)
    for (int x = 0; x < 37; ++x) {
      const float d = frame.disparity.at(y, x);
      EXPECT_TRUE(d >= 0.0f && d <= 15.0f) << d;
      worst = std::max(worst, std::fabs(d - expected.Get(y * 37 + x)));
      const float c = frame.disparity.confidence.at<float>(y, x);
      EXPECT_TRUE(c > 0.0f && c <= 1.0f) << c;
    }
  EXPECT_EQ(worst, 0.0);
  std::filesystem::remove(path);
}

TEST(LacGwcNetStage, CostOptionWritesTheFinalDistribution) {
  const std::string path = TempPath("dsr.safetensors");
  LacGwcNetStageOptions o = SmallModel(models::RefineMode::kNone, path);
  o.cost = true;
  LacGwcNetStage stage(o);
  StereoFrame frame;
  frame.left = RandomRgbImage(32, 16, 3);
  frame.right = RandomRgbImage(32, 16, 4);
  stage.Run(Context{}, &frame);
  ASSERT_EQ(frame.cost.num_disparities(), 16);
  ASSERT_EQ(frame.cost.polarity(), Polarity::kSimilarity);
  double sum = 0;
  for (int k = 0; k < 16; ++k) sum += frame.cost.Get(5, 7, k);
  EXPECT_NEAR(sum, 1.0, 1e-5);
  std::filesystem::remove(path);
}

// With Context::keep_sampling the stage reports its DSR neighbours (Figure 5 of the report):
// each node's point by CostReassemble's convention on the padded size, and normalised weights.
TEST(LacGwcNetStage, KeepSamplingWritesTheNeighboursOfTheRefinement) {
  const std::string path = TempPath("sampling.safetensors");
  LacGwcNetStageOptions o = SmallModel(models::RefineMode::kDsr, path);
  o.nodes = 2;
  StereoFrame frame;
  frame.left = RandomRgbImage(35, 19, 5);
  frame.right = RandomRgbImage(35, 19, 6);
  StereoFrame plain = frame;
  LacGwcNetStage(o).Run(Context{}, &plain);
  EXPECT_TRUE(plain.sampling.empty());
  Context context;
  context.keep_sampling = true;
  LacGwcNetStage(o).Run(context, &frame);
  ASSERT_EQ(frame.sampling.rows, 19);
  ASSERT_EQ(frame.sampling.cols, 35);
  ASSERT_EQ(frame.sampling.channels(), 6);

  Rng rng(0);
  models::LacGwcNet net(o.ToModelOptions(), &rng);
  LoadLacWeights(path, &net);
  net.Eval();
  NoGradGuard no_grad;
  const models::PaddedPair padded =
      models::PadToMultipleOf16(ImageToNetworkInput(frame.left), ImageToNetworkInput(frame.right));
  const models::LacGwcNetOutput out = net.Run(padded.left, padded.right);
  const int64_t hp = 32, wp = 48;
  for (auto [x, y] : {std::pair{0, 0}, std::pair{17, 9}, std::pair{34, 18}}) {
    const float* s = frame.sampling.ptr<float>(y) + x * 6;
    double m[2], sum = 0;
    for (int k = 0; k < 2; ++k) sum += m[k] = out.modulation.Get((k * hp + y) * wp + x);
    for (int k = 0; k < 2; ++k) {
      const double dy = out.offset.Get((k * hp + y) * wp + x), dx = out.offset.Get(((2 + k) * hp + y) * wp + x);
      const double px = std::clamp(x + 1 + dx, 0.0, wp - 1.0) * wp / (wp - 1.0) - 0.5;
      const double py = std::clamp(y + 1 + dy, 0.0, hp - 1.0) * hp / (hp - 1.0) - 0.5;
      EXPECT_NEAR(s[3 * k], px - x, 1e-4);
      EXPECT_NEAR(s[3 * k + 1], py - y, 1e-4);
      EXPECT_NEAR(s[3 * k + 2], m[k] / sum, 1e-6);
    }
  }
  std::filesystem::remove(path);
}

TEST(LacGwcNetStage, ConstructionIsCheapAndMissingWeightsFailOnRun) {
  LacGwcNetStageOptions o;  // the full 9.4M-parameter model, never built here
  LacGwcNetStage stage(o);
  StereoFrame frame;
  frame.left = RandomRgbImage(32, 16, 5);
  frame.right = RandomRgbImage(32, 16, 6);
  try {
    stage.Run(Context{}, &frame);
    FAIL() << "expected an error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("needs weights"), std::string::npos) << e.what();
  }
}

TEST(LacGwcNetStage, MismatchingWeightsNameTheFileAndTheKeys) {
  const std::string path = TempPath("none.safetensors");
  LacGwcNetStageOptions saved = SmallModel(models::RefineMode::kNone, path);
  LacGwcNetStageOptions o = saved;
  o.lsp = models::LspMode::kNone;  // the file has LSP weights and a 368-channel lastconv
  LacGwcNetStage stage(o);
  StereoFrame frame;
  frame.left = RandomRgbImage(32, 16, 7);
  frame.right = RandomRgbImage(32, 16, 8);
  try {
    stage.Run(Context{}, &frame);
    FAIL() << "expected an error";
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find("lastconv.0.0.weight"), std::string::npos) << m;
  }
  std::filesystem::remove(path);
}

TEST(LacGwcNetStage, MemoryBudgetIsCheckedBeforeAnythingIsBuilt) {
  LacGwcNetStageOptions o;
  o.weights = "/nonexistent.safetensors";
  LacGwcNetStage stage(o);
  StereoFrame frame;
  frame.left = RandomRgbImage(64, 32, 9);
  frame.right = RandomRgbImage(64, 32, 10);
  Context context;
  context.max_memory_bytes = 1 << 20;
  EXPECT_THROW(stage.Run(context, &frame), ResourceError);
}

// The estimate lets this size through; the activations themselves outgrow the budget. The run
// stops with the needed and allowed bytes (no OOM kill), holds nothing afterwards and leaves the
// frame as it was; the same run under a big budget succeeds.
TEST(LacGwcNetStage, ActivationsRunInsideTheContextsMemoryBudget) {
  const std::string path = TempPath("budget.safetensors");
  LacGwcNetStage stage(SmallModel(models::RefineMode::kCsr, path));
  StereoFrame frame;
  frame.left = RandomRgbImage(37, 21, 1);
  frame.right = RandomRgbImage(37, 21, 2);
  stage.Run(Context{}, &frame);  // builds the network: its weights are not activations
  ResetBufferPeaks();
  const int64_t live_before = GetBufferUsage().live_bytes;
  stage.Run(Context{}, &frame);
  const int64_t peak = GetBufferUsage().peak_live_bytes - live_before;
  const size_t estimate = stage.EstimatePeakBytes(37, 21);
  ASSERT_GT(peak, static_cast<int64_t>(estimate)) << "choose a size whose activations exceed the estimate";

  Context big;
  big.max_memory_bytes = static_cast<size_t>(peak) + 4096;
  StereoFrame ok;
  ok.left = frame.left;
  ok.right = frame.right;
  stage.Run(big, &ok);
  EXPECT_EQ(ok.disparity.width(), 37);

  Context small;
  small.max_memory_bytes = estimate;
  StereoFrame failed;
  failed.left = frame.left;
  failed.right = frame.right;
  try {
    stage.Run(small, &failed);
    FAIL() << "expected a ResourceError";
  } catch (const ResourceError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find("lac_gwcnet activations at 37x21, maxdisp 16 needs at least "), 0u) << m;
    EXPECT_NE(m.find("the memory budget is " + std::to_string(estimate) + " bytes"), std::string::npos) << m;
  }
  EXPECT_EQ(GetBufferUsage().live_bytes, live_before);
  EXPECT_TRUE(failed.disparity.values.empty());
  std::filesystem::remove(path);
}

TEST(BufferAllocator, TensorsAndCostVolumesShareOneCache) {
  ReleaseCachedBuffers();
  const void* tensor_buffer = nullptr;
  {
    Tensor t = Tensor::Empty({1 << 20});  // 4 MiB of float32
    tensor_buffer = t.raw();
  }
  CostVolume volume(256, 256, 0, 16, CostType::kF32, Polarity::kCost);  // 4 MiB
  EXPECT_EQ(static_cast<const void*>(volume.raw()), tensor_buffer);
}

TEST(ApplyWeightsOption, FillsTheOneLearnedStageAndRejectsAmbiguity) {
  RegisterBuiltinStages();
  const StageRegistry& registry = StageRegistry::Global();
  PipelineSpec spec = ApplyWeightsOption(ParsePipelineSpec("lac_gwcnet(n=2) > median"), "w.safetensors", registry);
  EXPECT_EQ(spec.ToString(), "lac_gwcnet(n=2,weights=w.safetensors) > median");
  EXPECT_EQ(ApplyWeightsOption(ParsePipelineSpec("census > wta"), "", registry).ToString(), "census > wta");
  EXPECT_THROW(ApplyWeightsOption(ParsePipelineSpec("census > wta"), "w.safetensors", registry), InvalidArgument);
  EXPECT_THROW(ApplyWeightsOption(ParsePipelineSpec("lac_gwcnet > lac_gwcnet"), "w.safetensors", registry),
               InvalidArgument);
  EXPECT_THROW(ApplyWeightsOption(ParsePipelineSpec("lac_gwcnet(weights=a.safetensors)"), "b.safetensors", registry),
               InvalidArgument);
  EXPECT_EQ(CountLearnedStages(ParsePipelineSpec("lac_gwcnet > median"), registry), 1);
}

TEST(LacGwcNetStage, PresetAndEveryTableThreeSpecBuildWithoutAllocatingTheNetwork) {
  RegisterBuiltinStages();
  ASSERT_NE(PresetRegistry::Global().Find("lac_gwcnet"), nullptr);
  for (const char* spec : {"lac_gwcnet", "lac_gwcnet(lsp=none,refine=none,unimodal=false)",
                           "lac_gwcnet(lsp=ss,refine=none)", "lac_gwcnet(lsp=sl,refine=none)",
                           "lac_gwcnet(refine=convnet)", "lac_gwcnet(refine=dsr,n=4)",
                           "lac_gwcnet(lsp_window=5,dilations=\"1,3\",lsp_channels=2)"}) {
    EXPECT_NO_THROW(BuildPipeline(ResolvePipelineSpec(spec), StageRegistry::Global())) << spec;
  }
  EXPECT_THROW(BuildPipeline(ParsePipelineSpec("lac_gwcnet(maxdisp=190)"), StageRegistry::Global()), InvalidArgument);
  EXPECT_THROW(BuildPipeline(ParsePipelineSpec("lac_gwcnet(dilations=\"1,x\")"), StageRegistry::Global()),
               InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn
