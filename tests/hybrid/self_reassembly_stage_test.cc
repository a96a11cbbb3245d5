// dsr / csr after classical stages: the stages against a naive double-precision re-assembly
// (edge-replicated padding, bilinear sampling with zero outside, the row fill of invalid
// disparities) on odd sizes, using the neighbours each stage reports in StereoFrame::sampling
// (the U-Net itself is checked against PyTorch in tests/lac); 1 vs 2 threads bit-identical;
// options, order and weight errors; the embedded weights behind sgm+dsr and sgm+csr; and the
// Trainables (a step lowers the loss; the spec rules of TrainableRegistry::Create).
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/optim.h"
#include "stereo/nn/stages/frame_bridge.h"
#include "stereo/nn/stages/self_reassembly_stage.h"
#include "stereo/nn/train/trainable.h"
#include "stereo/stages/builtin.h"
#include "../lac/random_rgb_image.h"

namespace stereo::nn {
namespace {

using testing::RandomRgbImage;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("stereo_self_reassembly_" + std::to_string(::getpid()) + "_" + name)).string();
}

// A random narrow module (K = 3, width 4) saved to a file, and the options that load it.
SelfReassemblyStageOptions SmallModule(const std::string& path, uint64_t seed = 3) {
  SelfReassemblyStageOptions o;
  o.nodes = 3;
  o.width = 4;
  o.weights = path;
  Rng rng(seed);
  refine::SelfReassembly module(o.ToModuleOptions(), &rng);
  module.SaveSafetensors(path);
  return o;
}

StereoFrame Frame(int w, int h, uint64_t seed, int min_disparity, int max_disparity) {
  StereoFrame frame;
  frame.left = RandomRgbImage(w, h, seed);
  frame.right = RandomRgbImage(w, h, seed + 1);
  frame.min_disparity = min_disparity;
  frame.max_disparity = max_disparity;
  return frame;
}

// A smooth disparity with a few invalid pixels, including a whole invalid row start.
DisparityMap TestDisparity(int w, int h) {
  DisparityMap d(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) d.at(y, x) = 3.0f + 0.2f * x + 0.1f * y + ((x * 7 + y * 3) % 5 == 0 ? 2.0f : 0.0f);
  for (int x = 0; x < 6; ++x) d.at(2, x) = DisparityMap::kInvalid;
  d.at(5, 9) = d.at(5, 10) = d.at(7, w - 1) = DisparityMap::kInvalid;
  return d;
}

// The naive rule: value at (x, y) of the frame-sized planes, edge-replicated up to hp x wp and
// zero beyond (bilinear sampling at sub-pixel points).
double Sample(const std::vector<std::vector<double>>& plane, int hp, int wp, double u, double v) {
  const int h = static_cast<int>(plane.size()), w = static_cast<int>(plane[0].size());
  auto at = [&](int y, int x) -> double {
    if (x < 0 || y < 0 || x >= wp || y >= hp) return 0.0;
    return plane[std::min(y, h - 1)][std::min(x, w - 1)];
  };
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const double fx = u - x0, fy = v - y0;
  return (1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1)) + fy * ((1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1));
}

// sum_k w_k value(p + o_k), from the neighbours in frame.sampling.
double NaiveReassembled(const std::vector<std::vector<double>>& plane, const cv::Mat& sampling, int x, int y) {
  const int h = static_cast<int>(plane.size()), w = static_cast<int>(plane[0].size());
  const int hp = (h + 15) / 16 * 16, wp = (w + 15) / 16 * 16;
  const int nodes = sampling.channels() / 3;
  const float* s = sampling.ptr<float>(y) + static_cast<size_t>(x) * 3 * nodes;
  double out = 0;
  for (int k = 0; k < nodes; ++k) out += s[3 * k + 2] * Sample(plane, hp, wp, x + s[3 * k], y + s[3 * k + 1]);
  return out;
}

// Nearest valid pixel of the row (the left one on a tie), 0 for an all-invalid row.
std::vector<std::vector<double>> NaiveFilled(const DisparityMap& d) {
  std::vector<std::vector<double>> out(d.height(), std::vector<double>(d.width(), 0.0));
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x)
      for (int r = 0; r < d.width(); ++r) {
        if (x - r >= 0 && std::isfinite(d.at(y, x - r))) { out[y][x] = d.at(y, x - r); break; }
        if (x + r < d.width() && std::isfinite(d.at(y, x + r))) { out[y][x] = d.at(y, x + r); break; }
      }
  return out;
}

Context SamplingContext() {
  Context c;
  c.keep_sampling = true;
  return c;
}

TEST(DsrStage, MatchesNaiveReassemblyOnOddSizes) {
  const SelfReassemblyStageOptions o = SmallModule(TempPath("dsr_naive.safetensors"));
  for (auto [w, h] : {std::pair{37, 23}, std::pair{16, 16}, std::pair{53, 19}}) {
    StereoFrame frame = Frame(w, h, 5, -4, 12);
    frame.disparity = TestDisparity(w, h);
    const DisparityMap input = frame.disparity;
    DsrStage(o).Run(SamplingContext(), &frame);
    ASSERT_EQ(frame.sampling.rows, h);
    ASSERT_EQ(frame.sampling.cols, w);
    ASSERT_EQ(frame.sampling.channels(), 3 * o.nodes);
    const auto filled = NaiveFilled(input);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        if (!std::isfinite(input.at(y, x))) {
          EXPECT_TRUE(std::isnan(frame.disparity.at(y, x))) << "invalid stays invalid at " << x << "," << y;
          continue;
        }
        const double expected = NaiveReassembled(filled, frame.sampling, x, y);
        ASSERT_NEAR(frame.disparity.at(y, x), expected, 1e-4 * (1 + std::fabs(expected))) << w << "x" << h << " at " << x << "," << y;
      }
    EXPECT_TRUE(frame.disparity.confidence.empty());
  }
}

TEST(CsrStage, MatchesNaiveReassemblyOfEveryLevelOnOddSizes) {
  const SelfReassemblyStageOptions o = SmallModule(TempPath("csr_naive.safetensors"));
  const int w = 29, h = 21, levels = 7;
  StereoFrame frame = Frame(w, h, 9, -2, -2 + levels);
  frame.cost.Reset(w, h, -2, levels, CostType::kF32, Polarity::kSimilarity);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < levels; ++k) frame.cost.pixel<float>(y, x)[k] = std::sin(0.3f * x + 0.7f * y + 1.3f * k);
  const CostVolume input = frame.cost;  // a deep copy
  CsrStage(o).Run(SamplingContext(), &frame);
  ASSERT_EQ(frame.cost.num_disparities(), levels);
  for (int k = 0; k < levels; ++k) {
    std::vector<std::vector<double>> plane(h, std::vector<double>(w));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) plane[y][x] = input.pixel<float>(y, x)[k];
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double expected = NaiveReassembled(plane, frame.sampling, x, y);
        ASSERT_NEAR(frame.cost.pixel<float>(y, x)[k], expected, 1e-4) << "level " << k << " at " << x << "," << y;
      }
  }
}

TEST(SelfReassemblyStages, OutputDoesNotDependOnTheThreadCount) {
  const SelfReassemblyStageOptions o = SmallModule(TempPath("threads.safetensors"));
  RegisterBuiltinStages();
  for (const char* chain : {"census(w=5,h=3) > sgm(paths=4) > wta > dsr(nodes=3,width=4)",
                            "census(w=5,h=3) > sgm(paths=4) > to_logits(t=8) > csr(nodes=3,width=4) > regress"}) {
    std::vector<std::vector<char>> maps;
    for (int threads : {1, 2}) {
      Pipeline p = BuildPipeline(ApplyWeightsOption(ParsePipelineSpec(chain), o.weights, StageRegistry::Global()),
                                 StageRegistry::Global());
      StereoFrame frame = Frame(43, 26, 13, 0, 12);
      Context context;
      context.num_threads = threads;
      p.Run(context, &frame);
      const char* b = reinterpret_cast<const char*>(frame.disparity.values.data);
      maps.emplace_back(b, b + frame.disparity.values.total() * sizeof(float));
    }
    EXPECT_EQ(maps[0], maps[1]) << chain;
  }
  SetNumThreads(-1);
}

TEST(SelfReassemblyStages, OptionsOrderAndWeightErrorsNameTheProblem) {
  RegisterBuiltinStages();
  std::string error;
  SelfReassemblyStageOptions o;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.nodes = 17;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("nodes"), std::string::npos) << error;
  // csr without a logits volume, dsr without a disparity: the pipeline or the stage says what is missing.
  try {
    BuildPipeline(ParsePipelineSpec("census > sgm > csr > regress"), StageRegistry::Global());
    StereoFrame frame = Frame(33, 17, 1, 0, 8);
    Pipeline p = BuildPipeline(ParsePipelineSpec("census > sgm > csr > regress"), StageRegistry::Global());
    p.Run(Context{}, &frame);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("to_logits"), std::string::npos) << e.what();
  }
  EXPECT_THROW(BuildPipeline(ParsePipelineSpec("census > dsr"), StageRegistry::Global()), SpecError);
  StereoFrame no_disparity = Frame(20, 20, 1, 0, 8);
  EXPECT_THROW(DsrStage(SmallModule(TempPath("nodisp.safetensors"))).Run(Context{}, &no_disparity), InvalidArgument);
  // Weights of another width: the message names the stage, the configuration and a key.
  SelfReassemblyStageOptions wrong = SmallModule(TempPath("mismatch.safetensors"));
  wrong.width = 8;
  try {
    LoadSelfReassembly(ReassemblyTarget::kDisparity, wrong);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("dsr"), std::string::npos) << m;
    EXPECT_NE(m.find("width=8"), std::string::npos) << m;
    EXPECT_NE(m.find("feature_net.Conv1"), std::string::npos) << m;
  }
  wrong = SmallModule(TempPath("nodes.safetensors"));
  wrong.nodes = 2;
  EXPECT_THROW(LoadSelfReassembly(ReassemblyTarget::kLogits, wrong), InvalidArgument);
  wrong.weights = TempPath("missing.safetensors");
  EXPECT_THROW(LoadSelfReassembly(ReassemblyTarget::kLogits, wrong), IoError);
  // Non-finite logits are refused with their position.
  StereoFrame frame = Frame(20, 18, 2, 0, 4);
  frame.cost.Reset(20, 18, 0, 4, CostType::kF32, Polarity::kSimilarity);
  for (size_t i = 0; i < frame.cost.num_elements(); ++i) frame.cost.data<float>()[i] = 0.5f;
  frame.cost.pixel<float>(3, 5)[2] = -INFINITY;
  try {
    CsrStage(SmallModule(TempPath("inf.safetensors"))).Run(Context{}, &frame);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("x=5, y=3, level 2"), std::string::npos) << e.what();
  }
}

TEST(SelfReassemblyStages, EmbeddedWeightsAreTheCommittedFilesAndDriveThePresets) {
  RegisterBuiltinStages();
  for (auto [target, file, preset] :
       {std::tuple{ReassemblyTarget::kDisparity, "dsr.safetensors", "sgm+dsr"},
        std::tuple{ReassemblyTarget::kLogits, "csr.safetensors", "sgm+csr"}}) {
    const std::string path = std::string(STEREO_SOURCE_DIR) + "/nets/stages/weights/" + file;
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    const std::string& embedded = target == ReassemblyTarget::kDisparity ? EmbeddedDsrWeights() : EmbeddedCsrWeights();
    ASSERT_EQ(embedded.size(), std::filesystem::file_size(path)) << file;
    EXPECT_LT(embedded.size(), 5u << 20) << file;
    // The preset runs without weights on an odd size and range; the same chain with the file
    // named gives the same disparity bit for bit.
    Pipeline from_embedded = BuildPipeline(ResolvePipelineSpec(preset), StageRegistry::Global());
    Pipeline from_file = BuildPipeline(ApplyWeightsOption(ResolvePipelineSpec(preset), path, StageRegistry::Global()),
                                       StageRegistry::Global());
    StereoFrame a = Frame(61, 35, 21, 0, 13), b = Frame(61, 35, 21, 0, 13);
    from_embedded.Run(Context{}, &a);
    from_file.Run(Context{}, &b);
    ASSERT_EQ(a.disparity.width(), 61);
    ASSERT_EQ(a.disparity.height(), 35);
    EXPECT_EQ(0, std::memcmp(a.disparity.values.data, b.disparity.values.data, 61 * 35 * sizeof(float))) << preset;
    EXPECT_GT(a.disparity.Density(), 0.9) << preset;
  }
}

TEST(SelfReassemblyTrainables, AStepOnTheClassicalOutputLowersTheLoss) {
  RegisterBuiltinStages();
  train::TrainConfig config;
  config.max_disp = 16;
  for (const char* model : {"census(w=5,h=3) > sgm(paths=4) > wta > fill > dsr(nodes=2,width=4)",
                            "census(w=5,h=3) > sgm(paths=4) > to_logits(t=8) > csr(nodes=2,width=4)"}) {
    std::unique_ptr<train::Trainable> t = train::TrainableRegistry::Global().Create(model, config, 7);
    EXPECT_NE(t->spec().find(std::string(model).substr(0, 10)), std::string::npos) << t->spec();
    // A 48 x 32 pair shifted by 4 px with its ground truth, as the data stream gives it.
    train::Batch batch;
    StereoFrame f = Frame(52, 32, 3, 0, 8);
    cv::Mat left = f.left.pixels(cv::Rect(4, 0, 48, 32)).clone(), right = f.left.pixels(cv::Rect(0, 0, 48, 32)).clone();
    batch.left = ImageToNetworkInput(Image{left});
    batch.right = ImageToNetworkInput(Image{right});
    batch.gt = Tensor::Full({1, 32, 48}, 4.0);
    t->module().Train();
    Adam adam({ParamGroup{t->module().Parameters()}}, AdamOptions{});
    const double before = t->Loss(batch).total.item();
    for (int i = 0; i < 5; ++i) {
      adam.ZeroGrad();
      t->Loss(batch).total.Backward();
      adam.Step();
    }
    EXPECT_LT(t->Loss(batch).total.item(), before) << model;
  }
  // A refinement needs its classical input, and only the last stage may be learned.
  EXPECT_THROW(train::TrainableRegistry::Global().Create("dsr", config, 1), SpecError);
  EXPECT_THROW(train::TrainableRegistry::Global().Create("learned_cost > sgm > wta > dsr", config, 1), SpecError);
}

}  // namespace
}  // namespace stereo::nn
