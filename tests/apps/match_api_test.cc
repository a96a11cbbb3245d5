// The one-call C++ API (stereo/stages/match.h): registers the built-ins itself, agrees with the
// Pipeline API, and rejects bad options and inputs with clear errors.
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/stages/builtin.h"
#include "stereo/stages/match.h"

namespace stereo {
namespace {

datasets::SyntheticPair Pair(int channels = 1) {
  datasets::SyntheticOptions options;
  options.width = 101;  // odd sizes
  options.height = 67;
  options.channels = channels;
  options.seed = 11;
  return datasets::MakeSyntheticPair(options);
}

bool SameMap(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const float u = a.at<float>(y, x), v = b.at<float>(y, x);
      if (std::isnan(u) != std::isnan(v) || (!std::isnan(u) && u != v)) return false;
    }
  }
  return true;
}

TEST(MatchApi, RegistersTheBuiltinStagesItselfAndAgreesWithThePipelineApi) {
  // A fresh process: nothing registered yet (the README's "unknown stage 'census'" trap).
  ASSERT_EQ(StageRegistry::Global().Find("census"), nullptr);
  const datasets::SyntheticPair pair = Pair();
  MatchOptions options;
  options.max_disparity = pair.max_disparity;
  const DisparityMap d = Match(pair.left.pixels, pair.right.pixels, "sgm", options);
  ASSERT_EQ(d.width(), 101);
  ASSERT_EQ(d.height(), 67);

  Pipeline pipeline = BuildPipeline(ResolvePipelineSpec("sgm"), StageRegistry::Global());
  StereoFrame frame;
  frame.left = pair.left;
  frame.right = pair.right;
  frame.max_disparity = pair.max_disparity;
  pipeline.Run(Context{}, &frame);
  EXPECT_TRUE(SameMap(d.values, frame.disparity.values));
  size_t good = 0;
  for (int y = 0; y < d.height(); ++y) {
    for (int x = 0; x < d.width(); ++x) {
      if (std::fabs(d.at(y, x) - pair.ground_truth.at(y, x)) <= 1.0f) ++good;
    }
  }
  EXPECT_GT(good, static_cast<size_t>(0.85 * 101 * 67));
}

// BuiltinModules() is what registered itself: every built-in stage belongs to a listed module,
// every listed module registered a stage, and the presets' stages come from the modules they name.
TEST(MatchApi, BuiltinModulesAreTheModulesThatRegisteredThemselves) {
  const std::vector<std::string> modules = BuiltinModules();
  EXPECT_EQ(modules, (std::vector<std::string>{"census", "costs", "baselines", "lsp_cost", "aggregation",
                                               "refine", "nn_stages"}));
  std::vector<std::string> used;
  for (const StageInfo* info : StageRegistry::Global().List()) {
    EXPECT_NE(std::find(modules.begin(), modules.end(), info->module), modules.end())
        << info->name << " is in module '" << info->module << "'";
    used.push_back(info->module);
  }
  for (const std::string& module : modules) {
    EXPECT_NE(std::find(used.begin(), used.end(), module), used.end()) << module << " registered no stage";
  }
  const std::pair<const char*, const char*> kStageModules[] = {
      {"census", "census"}, {"ad", "costs"},  {"adcensus", "costs"}, {"opencv_sgbm", "baselines"},
      {"lsp", "lsp_cost"},  {"sgm", "aggregation"}, {"median", "refine"}, {"lac_gwcnet", "nn_stages"}};
  for (const auto& [stage, module] : kStageModules) {
    const StageInfo* info = StageRegistry::Global().Find(stage);
    ASSERT_NE(info, nullptr) << stage;
    EXPECT_EQ(info->module, module) << stage;
  }
}

TEST(MatchApi, MatcherIsReusableAndThreadCountIndependent) {
  const datasets::SyntheticPair pair = Pair(3);
  Matcher matcher("census > sgm(paths=4) > wta");
  MatchOptions options;
  options.max_disparity = pair.max_disparity;
  options.num_threads = 1;
  MatchReport report;
  const DisparityMap a = matcher.Run(pair.left, pair.right, options, &report);
  options.num_threads = 2;
  const DisparityMap b = matcher.Run(pair.left, pair.right, options);
  EXPECT_TRUE(SameMap(a.values, b.values));
  EXPECT_EQ(report.spec, "census > sgm(paths=4) > wta");
  EXPECT_EQ(report.max_disparity, pair.max_disparity);
  // census > sgm > wta runs as one fused kernel (fusion.h): one timing entry, marked fused.
  ASSERT_EQ(report.timings.size(), 1u);
  EXPECT_EQ(report.timings[0].name, "census>sgm>wta");
  EXPECT_TRUE(report.timings[0].fused);
}

TEST(MatchApi, EmptySpecIsTheDefaultPresetAndTheSpecRangeApplies) {
  Matcher matcher("");
  EXPECT_EQ(matcher.spec().name, DefaultPresetName());
  const datasets::SyntheticPair pair = Pair();
  MatchReport report;
  matcher.Run(pair.left, pair.right, MatchOptions{}, &report);
  EXPECT_EQ(report.min_disparity, 0);
  EXPECT_EQ(report.max_disparity, 64);
}

TEST(MatchApi, GrayPairedWithColourIsConvertedOrRefused) {
  const datasets::SyntheticPair gray = Pair(1), colour = Pair(3);
  MatchOptions options;
  options.max_disparity = 24;
  MatchReport report;
  Matcher matcher("census > wta");
  const DisparityMap d = matcher.Run(gray.left, colour.right, options, &report);
  EXPECT_TRUE(report.converted_to_gray);
  EXPECT_EQ(d.width(), 101);
  options.convert_mixed_channels = false;
  EXPECT_THROW(matcher.Run(gray.left, colour.right, options), InvalidArgument);
}

TEST(MatchApi, BadOptionsAndInputsThrowNamingTheProblem) {
  const datasets::SyntheticPair pair = Pair();
  MatchOptions options;
  options.num_threads = 0;
  try {
    Match(pair.left.pixels, pair.right.pixels, "sgm", options);
    FAIL() << "threads 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("num_threads must be -1"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << "library errors name no CLI flag: " << e.what();
  }
  options = MatchOptions{};
  options.min_disparity = 10;
  options.max_disparity = 10;
  EXPECT_THROW(Match(pair.left.pixels, pair.right.pixels, "sgm", options), InvalidArgument);
  EXPECT_THROW(Match(cv::Mat(), pair.right.pixels, "sgm"), InvalidArgument);
  EXPECT_THROW(Match(pair.left.pixels, pair.right.pixels, "census > sgmm > wta"), SpecError);
}

TEST(MatchApi, ProgressRisesToOneAcrossTheStages) {
  const datasets::SyntheticPair pair = Pair();
  std::vector<double> seen;
  MatchOptions options;
  options.max_disparity = 24;
  options.progress = [&](double f) { seen.push_back(f); };
  Match(pair.left.pixels, pair.right.pixels, "census > sgm(paths=4) > wta > median(k=3)", options);
  // census > sgm > wta runs fused (one step), then median: two steps.
  ASSERT_GE(seen.size(), 3u);  // at least each step's start and the end
  EXPECT_EQ(seen.front(), 0.0);
  EXPECT_EQ(seen.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_NE(std::find(seen.begin(), seen.end(), 0.5), seen.end());  // step 2 of 2 (median) starts at 1/2
}

TEST(MatchApi, LongStagesReportProgressWithinTheirShare) {
  const datasets::SyntheticPair pair = Pair();
  std::vector<double> seen;
  MatchOptions options;
  options.max_disparity = 24;
  options.progress = [&](double f) { seen.push_back(f); };
  Match(pair.left.pixels, pair.right.pixels, "ad > cbca(iterations=4) > wta", options);
  // cbca is stage 2 of 3: its 5 passes report inside [1/3, 2/3].
  const size_t inside = std::count_if(seen.begin(), seen.end(), [](double f) {
    return f > 1.0 / 3.0 + 1e-9 && f < 2.0 / 3.0 - 1e-9;
  });
  EXPECT_EQ(inside, 4u);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
}

TEST(MatchApi, LibraryErrorsNameNoCommandLineFlag) {
  const datasets::SyntheticPair pair = Pair();
  MatchOptions options;
  options.max_disparity = 500;  // wider than the 101 px image
  try {
    Match(pair.left.pixels, pair.right.pixels, "sad", options);
    FAIL() << "a range wider than the image was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("wider than the image"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
  }
  options.max_disparity = 24;
  options.max_memory_bytes = 1000;
  try {
    Match(pair.left.pixels, pair.right.pixels, "sad", options);
    FAIL() << "the memory budget was ignored";
  } catch (const ResourceError& e) {
    EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace stereo
