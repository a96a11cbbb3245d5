// Long stages report Context::progress: from the calling thread only, never decreasing, inside
// their own share of the pipeline, ending at 1; and a progress callback changes no output.
#include <algorithm>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "../refine/test_util.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

struct Case {
  std::string spec;
  bool fuse;
  int step, num_steps;  // the long stage's step in the (fused) plan
  int min_inside;        // reports it must make strictly inside its share
};

struct Outcome {
  cv::Mat disparity;
  std::vector<double> seen;
  bool foreign_thread = false;
};

Outcome RunSpec(const Case& c, int threads, bool with_progress) {
  RegisterBuiltinStages();
  datasets::SyntheticOptions so;
  so.width = 101;  // odd sizes
  so.height = 67;
  so.seed = 5;
  const datasets::SyntheticPair pair = datasets::MakeSyntheticPair(so);
  Pipeline pipeline = BuildPipeline(ParsePipelineSpec(c.spec), StageRegistry::Global());
  StereoFrame frame;
  frame.left = pair.left;
  frame.right = pair.right;
  frame.max_disparity = 24;
  Outcome run;
  Context context;
  context.num_threads = threads;
  context.fuse = c.fuse;
  const std::thread::id caller = std::this_thread::get_id();
  if (with_progress) {
    context.progress = [&](double f) {
      run.seen.push_back(f);
      if (std::this_thread::get_id() != caller) run.foreign_thread = true;
    };
  }
  pipeline.Run(context, &frame);
  run.disparity = frame.disparity.values.clone();
  return run;
}

using refine::testing::SameMap;  // NaN-aware exact equality

class StageProgress : public ::testing::TestWithParam<Case> {};

TEST_P(StageProgress, ReportsMonotoneFromTheCallerInsideItsShareAndChangesNoOutput) {
  const Case& c = GetParam();
  for (int threads : {1, 2}) {
    SCOPED_TRACE(c.spec + (c.fuse ? " (fused)" : " (staged)") + ", threads " + std::to_string(threads));
    const Outcome quiet = RunSpec(c, threads, false);
    const Outcome run = RunSpec(c, threads, true);
    EXPECT_TRUE(SameMap(quiet.disparity, run.disparity));
    EXPECT_FALSE(run.foreign_thread) << "progress called from a worker thread";
    ASSERT_FALSE(run.seen.empty());
    EXPECT_EQ(run.seen.front(), 0.0);
    EXPECT_EQ(run.seen.back(), 1.0);
    EXPECT_TRUE(std::is_sorted(run.seen.begin(), run.seen.end()));
    // The stage's own reports, strictly inside [step/n, (step+1)/n] (the Pipeline reports only
    // the boundaries): rows or passes of the stage.
    const double lo = static_cast<double>(c.step) / c.num_steps, hi = static_cast<double>(c.step + 1) / c.num_steps;
    const auto inside = std::count_if(run.seen.begin(), run.seen.end(),
                                      [&](double f) { return f > lo + 1e-9 && f < hi - 1e-9; });
    // One thread: every chunk ends on the caller, so the count is fixed. With more, only the
    // caller reports and how many chunks it takes depends on scheduling (under load a worker may
    // take nearly all), so only the ordering and the caller-only rule above hold.
    if (threads == 1) {
      EXPECT_GE(inside, c.min_inside);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    LongStages, StageProgress,
    ::testing::Values(Case{"census > sgm(paths=8) > wta", true, 0, 1, 20},         // the fused kernel
                      Case{"census > sgm(paths=8) > wta", false, 1, 3, 20},        // 8-bit AVX2 sweeps
                      Case{"census > sgm(paths=16,p2=300) > wta", false, 1, 3, 20},  // 16-bit sweeps
                      Case{"ad > sgm(paths=4) > wta", false, 1, 3, 20},            // float input
                      Case{"adcensus > wta", true, 0, 2, 5},                       // 8-row chunks
                      Case{"adcensus(lambda_ad=10000) > scanline > wta", true, 1, 3, 4},  // per band
                      Case{"lsp > wta", true, 0, 2, 5},
                      Case{"ad > cbca(iterations=4) > wta", true, 1, 3, 4}));      // per pass

}  // namespace
}  // namespace stereo
