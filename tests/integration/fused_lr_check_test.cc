// census > sgm > wta(right=true) > lr_check fused into one kernel (lr_check's rows run inside
// the fused census > sgm > wta sweeps, stereo/aggregation/fused.h) against the same four stages
// run one by one: identical disparities (both views), outlier classes and errors, on an odd
// size with a negative minimum disparity, for 1 and 2 threads, in one pass and in bounded
// memory; and inside the sgm preset.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "stereo/aggregation/fused.h"
#include "stereo/aggregation/sgm.h"
#include "stereo/base/error.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/context.h"
#include "stereo/core/frame.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/simd.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

constexpr int kWidth = 157, kHeight = 233;

// Slanted objects up to disparity 30 with noise (the defaults otherwise), range [-5, 40).
StereoFrame Scene() {
  datasets::SyntheticOptions o;
  o.width = kWidth;
  o.height = kHeight;
  o.max_disparity = 30.0f;
  o.integer_disparities = false;
  o.noise_sigma = 6.0f;
  const datasets::SyntheticPair pair = datasets::MakeSyntheticPair(o);
  StereoFrame f;
  f.left = pair.left;
  f.right = pair.right;
  f.min_disparity = -5;
  f.max_disparity = 40;  // 45 disparities
  return f;
}

// `input` through the pipeline staged (default context) and fused with `fused_context`.
void RunStagedAndFused(Pipeline* pipeline, const StereoFrame& input, Context fused_context, StereoFrame* staged,
                       StereoFrame* fused) {
  *staged = input;
  *fused = input;
  Context staged_context;
  staged_context.fuse = false;
  pipeline->Run(staged_context, staged);
  fused_context.fuse = true;
  pipeline->Run(fused_context, fused);
}

// Pixels where the float maps differ, NaN equal to NaN (-1: size or type differs).
int Differences(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != CV_32FC1 || b.type() != CV_32FC1) return -1;
  int n = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const float u = a.at<float>(y, x), v = b.at<float>(y, x);
      n += std::isnan(u) ? !std::isnan(v) : !(u == v);
    }
  }
  return n;
}

Pipeline Build(const std::string& spec) {
  RegisterBuiltinStages();
  return BuildPipeline(ParsePipelineSpec(spec), StageRegistry::Global());
}

bool KernelAvailable() { return static_cast<int>(ActiveSimd()) >= static_cast<int>(SimdLevel::kAvx2); }

struct Chain {
  std::string spec;
  census::CensusOptions census;  // the spec's census and sgm options, for FusedBlockRows
  aggregation::SgmOptions sgm;
};

std::vector<Chain> Chains() {
  Chain a{"census > sgm(paths=8,p1=8,p2=77) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2)", {}, {}};
  a.sgm.num_paths = 8;
  a.sgm.p1 = 8;
  a.sgm.p2 = 77;
  Chain b{"census(w=9,h=9) > sgm(paths=4) > wta(right=true,uniqueness=5) > lr_check", {}, {}};
  b.census.window_h = 9;
  b.sgm.num_paths = 4;
  return {a, b};
}

// The smallest budget under which the fused kernel runs in bounded memory (checkpointed blocks).
size_t BoundedBudget(const Chain& chain, int nd) {
  Context context;
  for (double budget = 1 << 16; budget < 1e9; budget *= 1.1) {
    context.max_memory_bytes = static_cast<size_t>(budget);
    const int rows = aggregation::FusedBlockRows(context, chain.census, chain.sgm, kWidth, kHeight, nd);
    if (rows == 0) break;  // the one-pass state fits from here on
    try {
      StereoFrame probe = Scene();
      Pipeline pipeline = Build(chain.spec);
      pipeline.Run(context, &probe);
      return context.max_memory_bytes;
    } catch (const ResourceError&) {
      // below the smallest plan
    }
  }
  return 0;
}

TEST(FusedLrCheck, IdenticalToTheStagedStagesInOnePassAndInBoundedMemory) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU)";
  for (const Chain& chain : Chains()) {
    SCOPED_TRACE(chain.spec);
    Pipeline pipeline = Build(chain.spec);
    const StereoFrame input = Scene();
    StereoFrame staged, unused;
    RunStagedAndFused(&pipeline, input, Context{}, &staged, &unused);
    // The comparison has teeth: both kinds of outlier and many consistent pixels.
    EXPECT_GT(cv::countNonZero(staged.outliers == kOcclusion), 20);
    EXPECT_GT(cv::countNonZero(staged.outliers == kMismatch), 0);
    EXPECT_GT(cv::countNonZero(staged.outliers == kConsistent), kWidth * kHeight / 2);
    const size_t bounded = BoundedBudget(chain, input.num_disparities());
    ASSERT_GT(bounded, 0u) << "no budget gives the bounded kernel";
    // 0: one pass; `bounded`: checkpointed blocks, lr_check after them.
    for (size_t max_memory : {size_t{0}, bounded}) {
      for (int threads : {1, 2}) {
        SCOPED_TRACE("max_memory " + std::to_string(max_memory) + ", " + std::to_string(threads) + " thread(s)");
        Context context;
        context.num_threads = threads;
        context.max_memory_bytes = max_memory;
        StereoFrame fused;
        RunStagedAndFused(&pipeline, input, context, &staged, &fused);
        ASSERT_EQ(pipeline.timings().size(), 1u);
        EXPECT_TRUE(pipeline.timings()[0].fused);
        EXPECT_EQ(pipeline.timings()[0].name, "census>sgm>wta>lr_check");
        EXPECT_EQ(Differences(fused.disparity.values, staged.disparity.values), 0);
        EXPECT_EQ(Differences(fused.disparity_right.values, staged.disparity_right.values), 0);
        ASSERT_EQ(fused.outliers.size(), staged.outliers.size());
        ASSERT_EQ(fused.outliers.type(), CV_8UC1);
        EXPECT_EQ(cv::countNonZero(fused.outliers != staged.outliers), 0);
      }
    }
  }
}

// The sgm preset (census > sgm > wta > lr_check > fill > median): its first four stages run as
// the one fused step and the final map is the staged one.
TEST(FusedLrCheck, SgmPresetFusesItsFirstFourStagesWithTheSameResult) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU)";
  RegisterBuiltinStages();
  Pipeline pipeline = BuildPipeline(ResolvePipelineSpec("sgm"), StageRegistry::Global());
  StereoFrame staged, fused;
  RunStagedAndFused(&pipeline, Scene(), Context{}, &staged, &fused);
  ASSERT_EQ(pipeline.timings().size(), 3u);
  EXPECT_EQ(pipeline.timings()[0].name, "census>sgm>wta>lr_check");
  EXPECT_TRUE(pipeline.timings()[0].fused);
  EXPECT_EQ(Differences(fused.disparity.values, staged.disparity.values), 0);
  EXPECT_EQ(cv::countNonZero(fused.outliers != staged.outliers), 0);
  EXPECT_GT(staged.disparity.Density(), 0.9);  // filled
}

}  // namespace
}  // namespace stereo
