// The fused census > sgm > wta kernel against the staged chain it replaces: bit-identical left and
// right disparities (NaN == NaN) on odd sizes, negative minimum disparities, D not a multiple of
// 32 or 64, every path count, subpixel mode, uniqueness, adaptive P2 and one or two descriptor
// words, for 1 and 2 threads; and the Pipeline's choice of when to fuse.
#include <cstdlib>
#include <cstdint>
#include <memory>
#include <algorithm>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "stereo/aggregation/fused.h"
#include "stereo/base/error.h"
#include "stereo/core/fusion.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/simd.h"
#include "disparity_differences.h"

namespace stereo::aggregation {
namespace {

// A textured pair: blocky noise, the right view the left shifted by a disparity that varies
// with the row and column (so WTA has real work), plus noise of its own.
// `colour`: BGR views (CV_32FC3), which the kernel converts to gray itself.
StereoFrame Pair(int w, int h, int dmin, int nd, unsigned seed, bool colour = false) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> tex(0.0f, 255.0f), noise(-6.0f, 6.0f);
  const int pad = nd + std::abs(dmin) + 8;
  std::vector<float> scene(static_cast<size_t>(w + 2 * pad) * h);
  for (float& v : scene) v = tex(rng);
  cv::Mat l(h, w, CV_32FC1), r(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int d = dmin + ((x / 17 + y / 13) * 7) % nd;
      l.at<float>(y, x) = std::clamp(scene[static_cast<size_t>(y) * (w + 2 * pad) + x + pad] + noise(rng), 0.0f, 255.0f);
      r.at<float>(y, x) = std::clamp(scene[static_cast<size_t>(y) * (w + 2 * pad) + x + pad + d] + noise(rng), 0.0f, 255.0f);
    }
  }
  StereoFrame f;
  f.left.pixels = l;
  f.right.pixels = r;
  if (colour) {  // three channels around the gray texture, each with noise of its own
    for (cv::Mat* view : {&f.left.pixels, &f.right.pixels}) {
      cv::Mat bgr(h, w, CV_32FC3);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          for (int c = 0; c < 3; ++c) bgr.at<cv::Vec3f>(y, x)[c] = std::clamp(view->at<float>(y, x) + noise(rng), 0.0f, 255.0f);
      *view = bgr;
    }
  }
  f.min_disparity = dmin;
  f.max_disparity = dmin + nd;
  return f;
}

struct Case {
  int w, h, dmin, nd;
  int cw = 9, ch = 7;  // census window
  int paths = 8;
  float p1 = 8, p2 = 77;
  bool adaptive = false;
  Subpixel subpixel = Subpixel::kParabola;
  int uniqueness = 0;
  bool right = true;
  bool colour = false;  // BGR views
};

std::string Describe(const Case& c) {
  return std::to_string(c.w) + "x" + std::to_string(c.h) + " [" + std::to_string(c.dmin) + ", " +
         std::to_string(c.dmin + c.nd) + ") census " + std::to_string(c.cw) + "x" + std::to_string(c.ch) +
         " paths=" + std::to_string(c.paths) + " p2=" + std::to_string(c.p2) +
         " adaptive=" + std::to_string(c.adaptive) + " subpixel=" + std::to_string(static_cast<int>(c.subpixel)) +
         " uniqueness=" + std::to_string(c.uniqueness) + " right=" + std::to_string(c.right) +
         " colour=" + std::to_string(c.colour);
}

Pipeline Chain(const Case& c) {
  census::CensusOptions co;
  co.window_w = c.cw;
  co.window_h = c.ch;
  SgmOptions so;
  so.num_paths = c.paths;
  so.p1 = c.p1;
  so.p2 = c.p2;
  so.adaptive_p2 = c.adaptive;
  WtaOptions wo;
  wo.subpixel = c.subpixel;
  wo.uniqueness = c.uniqueness;
  wo.right = c.right;
  Pipeline p;
  p.Add(std::make_unique<census::CensusCostStage>(co));
  p.Add(std::make_unique<SgmStage>(so));
  p.Add(std::make_unique<WtaStage>(wo));
  return p;
}

using testing::Differences;

class FusedCensusSgmWta : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { RegisterFusedKernels(&FusionRegistry::Global()); }
  static bool KernelAvailable() { return static_cast<int>(ActiveSimd()) >= static_cast<int>(SimdLevel::kAvx2); }

  // Runs the chain staged and fused; expects identical outputs and that the fused run really
  // ran the fused kernel (`expect_fused`).
  // max_memory: Context::max_memory_bytes of the fused runs (the staged run has none).
  static void ExpectIdentical(const Case& c, bool expect_fused = true, size_t max_memory = 0) {
    SCOPED_TRACE(Describe(c) + " max_memory=" + std::to_string(max_memory));
    const StereoFrame input = Pair(c.w, c.h, c.dmin, c.nd, static_cast<unsigned>(c.w * 31 + c.nd), c.colour);
    Pipeline pipeline = Chain(c);
    StereoFrame staged = input, fused = input;
    Context context;
    context.num_threads = 2;
    context.fuse = false;
    pipeline.Run(context, &staged);
    ASSERT_EQ(pipeline.timings().size(), 3u);
    for (int threads : {1, 2}) {
      context.fuse = true;
      context.num_threads = threads;
      context.max_memory_bytes = max_memory;
      fused = input;
      pipeline.Run(context, &fused);
      ASSERT_EQ(pipeline.timings().size(), expect_fused ? 1u : 3u);
      EXPECT_EQ(pipeline.timings()[0].fused, expect_fused);
      if (expect_fused) {
        EXPECT_EQ(pipeline.timings()[0].name, "census>sgm>wta");
      }
      EXPECT_EQ(Differences(fused.disparity.values, staged.disparity.values), 0) << threads << " thread(s)";
      if (c.right) {
        EXPECT_EQ(Differences(fused.disparity_right.values, staged.disparity_right.values), 0)
            << "right view, " << threads << " thread(s)";
      }
    }
    // The comparison has teeth: the maps hold many distinct, mostly valid values.
    EXPECT_GT(staged.disparity.Density(), 0.3);
  }
};

TEST_F(FusedCensusSgmWta, IdenticalToTheStagedChainOnOddSizesAndRanges) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  const Case cases[] = {
      {131, 97, -5, 37},  // negative minimum, D odd
      {67, 29, 0, 64},    // D a multiple of 32 and 64: streamed state rows
      {200, 45, 3, 96},   // D a multiple of 32, not 64
      {93, 41, -3, 23},   // fewer disparities than one 32-lane chunk
      {150, 33, -20, 100},
      {141, 53, 0, 70},   // Middlebury-Q's D: the packed state's pixels 72 bytes apart (not aligned)
      {181, 23, -1, 129},  // a last group of one value
      {133, 31, -2, 128},  // KITTI's D, 256 and 512: the 64-lane sweep's constant-chunk bodies
      {263, 19, 0, 256},
      {517, 9, 1, 512},
      {419, 13, -3, 128},  // wide: many pixels whose winner the backward sweep finds over all of D
  };
  for (const Case& base : cases) {
    for (int paths : {4, 8, 16}) {
      Case c = base;
      c.paths = paths;
      ExpectIdentical(c);
    }
  }
}

// The bounded-memory form (checkpointed sweeps over blocks of rows) under budgets from the
// tightest it can meet to just under the one-pass state: tall and short blocks, blocks that do not
// divide the height, a last block of one row.
TEST_F(FusedCensusSgmWta, BoundedMemoryRunsAreIdenticalForEveryBlockHeight) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  // Tall and narrow: the checkpoints and block buffers undercut the one-pass state (H x W x D)
  // only once the image is much taller than a block.
  const Case cases[] = {{97, 301, -5, 37}, {83, 257, 3, 64}, {131, 211, 0, 96}, {61, 263, -3, 23}, {131, 301, 0, 128}};
  for (const Case& base : cases) {
    for (int paths : {4, 8, 16}) {
      Case c = base;
      c.paths = paths;
      c.adaptive = paths == 8;
      census::CensusOptions co;
      SgmOptions so;
      so.num_paths = paths;
      so.p1 = c.p1;
      so.p2 = c.p2;
      so.adaptive_p2 = c.adaptive;
      std::set<int> heights;
      Context context;
      for (double budget = 1 << 12; budget < 1e9; budget *= 1.05) {
        context.max_memory_bytes = static_cast<size_t>(budget);
        const int rows = FusedBlockRows(context, co, so, c.w, c.h, c.nd);
        if (rows == 0) break;  // the one-pass state fits from here on
        if (heights.count(rows) != 0) continue;
        SCOPED_TRACE("blocks of " + std::to_string(rows) + " rows");
        try {
          StereoFrame probe = Pair(c.w, c.h, c.dmin, c.nd, 1);
          Pipeline pipeline = Chain(c);
          pipeline.Run(context, &probe);
        } catch (const ResourceError& e) {
          EXPECT_NE(std::string(e.what()).find("in blocks of " + std::to_string(rows) + " rows"), std::string::npos)
              << e.what();
          continue;  // below the smallest plan: refused up front, with the plan named
        }
        heights.insert(rows);
        ExpectIdentical(c, true, context.max_memory_bytes);
      }
      EXPECT_GE(heights.size(), 3u) << Describe(c);
      EXPECT_TRUE(std::any_of(heights.begin(), heights.end(), [&](int b) { return c.h % b != 0; }));
    }
  }
}

// Rows of sums larger than 512 KiB with the plain WTA go through the second sweep part by part
// (fused_row_parts.h), in the one-pass kernel and in the bounded one's second sweeps; with a
// sub-pixel fit the whole row is kept. The staged chain's bits either way.
TEST_F(FusedCensusSgmWta, RowsLargerThanL2AreIdenticalOnePassAndBounded) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  Case c{1061, 97, -3, 512};
  c.subpixel = Subpixel::kNone;
  ASSERT_GT(static_cast<size_t>(c.w) * c.nd * 2, size_t{1} << 19);  // fused_row_parts.h
  ExpectIdentical(c);
  census::CensusOptions co;
  SgmOptions so;
  so.p1 = c.p1;
  so.p2 = c.p2;
  // The smallest budget whose bounded plan runs.
  Context context;
  size_t bounded = 0;
  for (double budget = 1 << 20; budget < 1e9 && bounded == 0; budget *= 1.1) {
    context.max_memory_bytes = static_cast<size_t>(budget);
    if (FusedBlockRows(context, co, so, c.w, c.h, c.nd) == 0) break;
    try {
      StereoFrame probe = Pair(c.w, c.h, c.dmin, c.nd, 1);
      Pipeline pipeline = Chain(c);
      pipeline.Run(context, &probe);
      bounded = context.max_memory_bytes;
    } catch (const ResourceError&) {  // below the smallest plan
    }
  }
  ASSERT_GT(bounded, 0u) << "no budget gave a bounded plan";
  ExpectIdentical(c, true, bounded);
  Case fitted = c;
  fitted.subpixel = Subpixel::kParabola;
  ExpectIdentical(fitted, true, bounded);
}

TEST_F(FusedCensusSgmWta, IdenticalForEveryWtaModeAndPenalty) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  for (Subpixel sp : {Subpixel::kNone, Subpixel::kParabola, Subpixel::kEquiangular}) {
    for (int uniqueness : {0, 15}) {
      Case c{101, 37, -4, 45};
      c.subpixel = sp;
      c.uniqueness = uniqueness;
      c.right = uniqueness == 0;
      c.adaptive = sp == Subpixel::kEquiangular;
      ExpectIdentical(c);
    }
  }
  Case large_p2{77, 31, 0, 50};
  large_p2.p1 = 3;
  large_p2.p2 = 193;  // 62 + 193 = 255: the largest P2 with 8-bit paths
  large_p2.adaptive = true;
  ExpectIdentical(large_p2);
}

TEST_F(FusedCensusSgmWta, IdenticalForOtherCensusWindows) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  Case small{85, 27, -2, 40};
  small.cw = 5;
  small.ch = 3;
  ExpectIdentical(small);
  Case two_words{85, 27, 0, 33};  // 9x9: 80 bits in two words
  two_words.cw = 9;
  two_words.ch = 9;
  two_words.p2 = 175;  // 80 + 175 = 255
  ExpectIdentical(two_words);
}

// BGR views: the kernel converts them to gray by blocks of rows as its census blocks need them
// (heights that are not a multiple of the 16-row block, windows reaching into the next block),
// one pass and bounded.
TEST_F(FusedCensusSgmWta, IdenticalOnColourViews) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  Case tall{97, 301, -5, 37};
  tall.colour = true;
  ExpectIdentical(tall);
  ExpectIdentical(tall, /*expect_fused=*/true, /*max_memory=*/1600000);  // bounded: blocks of rows
  Case nine{133, 47, 0, 128};
  nine.colour = true;
  nine.cw = 9;
  nine.ch = 9;
  nine.p2 = 175;
  ExpectIdentical(nine);
  Case short_one{85, 11, 2, 40};  // a single block, shorter than 16 rows
  short_one.colour = true;
  ExpectIdentical(short_one);
}

// Outside the kernel's range the chain runs staged: P2 too large for 8-bit paths at plan time,
// more than 1024 disparities at run time (the fused stage then runs the three stages itself).
// The kernel hands out its last maps again (no fresh pages per frame) only once no frame holds
// them: a frame kept by the caller is never written by a later run.
TEST_F(FusedCensusSgmWta, ReusesItsMapsOnlyOnceNoFrameHoldsThem) {
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  Case c{97, 31, -2, 64};
  Pipeline pipeline = Chain(c);
  Context context;
  context.num_threads = 2;
  const StereoFrame input_a = Pair(c.w, c.h, c.dmin, c.nd, 11), input_b = Pair(c.w, c.h, c.dmin, c.nd, 12);
  StereoFrame a = input_a;
  pipeline.Run(context, &a);
  ASSERT_TRUE(pipeline.timings()[0].fused);
  const cv::Mat a_left = a.disparity.values.clone(), a_right = a.disparity_right.values.clone();
  auto b = std::make_unique<StereoFrame>(input_b);
  pipeline.Run(context, b.get());
  // `a` still holds its maps: b got new ones and a's values are untouched.
  EXPECT_NE(b->disparity.values.data, a.disparity.values.data);
  EXPECT_NE(b->disparity_right.values.data, a.disparity_right.values.data);
  EXPECT_EQ(Differences(a.disparity.values, a_left), 0);
  EXPECT_EQ(Differences(a.disparity_right.values, a_right), 0);
  EXPECT_GT(Differences(b->disparity.values, a_left), c.w * c.h / 4);  // a different pair
  // Once b is gone its maps serve the next frame, which comes out as a fresh run's.
  const uchar* b_left = b->disparity.values.data;
  const uchar* b_right = b->disparity_right.values.data;
  b.reset();
  StereoFrame again = input_a;
  pipeline.Run(context, &again);
  EXPECT_EQ(again.disparity.values.data, b_left);
  EXPECT_EQ(again.disparity_right.values.data, b_right);
  EXPECT_EQ(Differences(again.disparity.values, a_left), 0);
  EXPECT_EQ(Differences(again.disparity_right.values, a_right), 0);
}

TEST_F(FusedCensusSgmWta, FallsBackToTheStagedChainOutsideItsRange) {
  Case big_p2{61, 23, 0, 30};
  big_p2.p2 = 194;
  ExpectIdentical(big_p2, /*expect_fused=*/false);
  EXPECT_FALSE(FusedCensusSgmWtaApplies(census::CensusOptions{}, SgmOptions{}, 1025));
  if (!KernelAvailable()) GTEST_SKIP() << "the fused kernel needs AVX2";
  Case wide{1040, 7, 0, 1030};
  wide.paths = 4;
  SCOPED_TRACE("1030 disparities");
  const StereoFrame input = Pair(wide.w, wide.h, wide.dmin, wide.nd, 5);
  Pipeline pipeline = Chain(wide);
  StereoFrame staged = input, fused = input;
  Context context;
  context.fuse = false;
  pipeline.Run(context, &staged);
  context.fuse = true;
  pipeline.Run(context, &fused);
  EXPECT_EQ(Differences(fused.disparity.values, staged.disparity.values), 0);
  EXPECT_FALSE(fused.cost.empty()) << "the fallback runs the staged chain";
}

// A stage after wta that reads the cost volume keeps the chain staged.
class ReadsCost : public Stage {
 public:
  std::string_view name() const override { return "reads_cost"; }
  StageKind kind() const override { return StageKind::kRefinement; }
  FieldSet inputs() const override { return kFieldCost | kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context&, StereoFrame* frame) const override {
    if (frame->cost.empty()) throw Error("reads_cost: no cost volume");
  }
};

TEST_F(FusedCensusSgmWta, LaterStagesThatNeedTheVolumeDisableFusion) {
  Case c{60, 20, 0, 16};
  Pipeline pipeline = Chain(c);
  pipeline.Add(std::make_unique<ReadsCost>());
  StereoFrame frame = Pair(c.w, c.h, c.dmin, c.nd, 9);
  pipeline.Run(Context{}, &frame);
  ASSERT_EQ(pipeline.timings().size(), 4u);
  for (const StageTiming& t : pipeline.timings()) EXPECT_FALSE(t.fused) << t.name;
  EXPECT_FALSE(frame.cost.empty());
}

// The path STEREO_SIMD asks for is the one the kernels use, unless the CPU lacks it.
TEST(SimdLevel, TheRequestedPathRuns) {
  const char* env = std::getenv("STEREO_SIMD");
  if (env == nullptr || *env == '\0') {
    EXPECT_EQ(ActiveSimd(), DetectedSimd());
    return;
  }
  const std::string wanted = env;
  if (static_cast<int>(DetectedSimd()) < static_cast<int>(wanted == "avx512" ? SimdLevel::kAvx512
                                                          : wanted == "avx2" ? SimdLevel::kAvx2
                                                                             : SimdLevel::kScalar)) {
    GTEST_SKIP() << "STEREO_SIMD=" << wanted << " but this CPU only has " << SimdLevelName(DetectedSimd());
  }
  EXPECT_EQ(std::string(SimdLevelName(ActiveSimd())), wanted);
}

TEST(FusedDram, EstimatesCountTheFullSizeBuffers) {
  // KITTI 1242x375, D = 128: 149 MB fused (10-bit state written and read; 238 MB for 16 paths'
  // uint16 state), 656 MB staged.
  EXPECT_NEAR(FusedDramBytes(1242, 375, 128) / 1e6, 149.0, 0.1);
  EXPECT_NEAR(FusedDramBytes(1242, 375, 128, 16) / 1e6, 238.5, 0.1);
  EXPECT_NEAR(StagedDramBytes(1242, 375, 128) / 1e6, 655.8, 0.1);
}

}  // namespace
}  // namespace stereo::aggregation
