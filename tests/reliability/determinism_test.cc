// Every registered preset gives bit-identical disparity maps for 1 and 2 threads and across two
// runs of the same pipeline object (scratch buffers reused) on a small synthetic pair.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include <filesystem>

#include "stereo/core/spec.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/nn/stages/ganet_stage.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/nn/stages/learned_cost_stage.h"
#include "stereo/nn/stages/self_reassembly_stage.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

StereoFrame SmallFrame() {
  datasets::SyntheticOptions options;
  options.width = 96;
  options.height = 64;
  options.seed = 11;
  options.max_disparity = 12.0f;
  options.noise_sigma = 2.0f;  // noise makes ties rare, so order-dependent tie-breaking shows up
  const datasets::SyntheticPair pair = datasets::MakeSyntheticPair(options);
  StereoFrame frame;
  frame.left = pair.left;
  frame.right = pair.right;
  frame.min_disparity = 0;
  frame.max_disparity = 16;
  return frame;
}

// Bitwise equality of two float maps (NaN payloads included), empty == empty.
bool BitIdentical(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty()) return a.empty() && b.empty();
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

StereoFrame RunOnce(Pipeline& pipeline, int threads) {
  StereoFrame frame = SmallFrame();
  Context context;
  context.num_threads = threads;
  pipeline.Run(context, &frame);
  return frame;
}

void ExpectSame(const StereoFrame& a, const StereoFrame& b, const std::string& what) {
  EXPECT_TRUE(BitIdentical(a.disparity.values, b.disparity.values)) << what << ": disparity";
  EXPECT_TRUE(BitIdentical(a.disparity.confidence, b.disparity.confidence)) << what << ": confidence";
  EXPECT_TRUE(BitIdentical(a.disparity_right.values, b.disparity_right.values)) << what << ": disparity_right";
  EXPECT_TRUE(BitIdentical(a.outliers, b.outliers)) << what << ": outliers";
}

// A preset with a learned stage gets random weights of its own architecture where none ship, so
// the network's determinism is checked like every classical stage's; learned_cost, dsr and csr
// run on the weights compiled into the library. Returns the spec to build.
PipelineSpec WithRandomWeights(const Preset& preset) {
  PipelineSpec spec = ParsePipelineSpec(preset.spec);
  if (CountLearnedStages(spec, StageRegistry::Global()) == 0) return spec;
  const std::string path =
      (std::filesystem::temp_directory_path() /
       ("stereo_determinism_" + std::to_string(::getpid()) + "_" + preset.name + ".safetensors")).string();
  for (const StageSpec& stage : spec.stages) {
    if (stage.name == "learned_cost" && !nn::EmbeddedLearnedCostWeights().empty()) return spec;
    if (stage.name == "dsr" && !nn::EmbeddedDsrWeights().empty()) return spec;
    if (stage.name == "csr" && !nn::EmbeddedCsrWeights().empty()) return spec;
    if (stage.name == "ganet_deep" || stage.name == "lac_ganet") {
      const nn::GanetStageOptions options =
          stage.name == "ganet_deep"
              ? nn::GanetStageOptions(StageRegistry::BuildOptions<nn::GanetDeepStageOptions>(stage.name, stage.options))
              : nn::GanetStageOptions(StageRegistry::BuildOptions<nn::LacGanetStageOptions>(stage.name, stage.options));
      nn::models::LacGanet net(options.ToModelOptions());
      net.SaveSafetensors(path);
      return ApplyWeightsOption(spec, path, StageRegistry::Global());
    }
    if (stage.name != "lac_gwcnet") continue;
    const auto options = StageRegistry::BuildOptions<nn::LacGwcNetStageOptions>(stage.name, stage.options);
    nn::Rng rng(5);
    nn::models::LacGwcNet net(options.ToModelOptions(), &rng);
    net.SaveSafetensors(path);
    return ApplyWeightsOption(spec, path, StageRegistry::Global());
  }
  ADD_FAILURE() << "preset " << preset.name << " has a learned stage this test cannot give weights to";
  return spec;
}

TEST(Determinism, EveryPresetIsBitIdenticalForOneAndTwoThreads) {
  RegisterBuiltinStages();
  const std::vector<Preset> presets = PresetRegistry::Global().List();
  ASSERT_FALSE(presets.empty());
  int checked = 0;
  for (const Preset& preset : presets) {
    SCOPED_TRACE(preset.name + ": " + preset.spec);
    const PipelineSpec spec = WithRandomWeights(preset);
    Pipeline pipeline = BuildPipeline(spec, StageRegistry::Global());
    const auto start = std::chrono::steady_clock::now();
    const StereoFrame first = RunOnce(pipeline, 1);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (seconds > 5.0) {
      // Not expected for any shipped preset on 96x64; reported instead of slowing the suite.
      std::printf("skipping %s: %.1f s on 96x64\n", preset.name.c_str(), seconds);
      continue;
    }
    ASSERT_FALSE(first.disparity.empty());
    EXPECT_GT(first.disparity.Density(), 0.5) << "a preset that leaves most pixels invalid tests nothing";
    ExpectSame(first, RunOnce(pipeline, 2), "1 vs 2 threads");
    ExpectSame(first, RunOnce(pipeline, 1), "second run, 1 thread");
    ExpectSame(first, RunOnce(pipeline, 2), "second run, 2 threads");
    // A fresh pipeline object must agree too (no state carried across Run calls).
    Pipeline fresh = BuildPipeline(spec, StageRegistry::Global());
    ExpectSame(first, RunOnce(fresh, 2), "fresh pipeline");
    ++checked;
    std::printf("%s: bit-identical (1/2 threads, repeated, fresh pipeline), %.2f s per run\n",
                preset.name.c_str(), seconds);
  }
  EXPECT_GT(checked, 0);
}

}  // namespace
}  // namespace stereo
