// The fused census > sgm > wta kernel against the textbook: SGM summed in int64 one path at a
// time (sgm_reference.h) on the census volume of the staged census stage, and a naive argmin with
// the same sub-pixel fit (wta_reference.h). fused_test.cc compares the fused kernel with the
// staged chain, which shares its 64-lane sweep: a wrong byte in that sweep would pass there and
// fail here (a wrong VPERMT2B index in the d + 1 neighbours passes fused_test and fails here).
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "disparity_differences.h"
#include "sgm_reference.h"
#include "stereo/aggregation/fused.h"
#include "stereo/aggregation/sgm.h"
#include "stereo/aggregation/wta.h"
#include "stereo/base/error.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/fusion.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/simd.h"
#include "wta_reference.h"

namespace stereo::aggregation {
namespace {

// Smooth ramps under noise, the right view shifted by a disparity that steps every 23 columns.
StereoFrame RampPair(int w, int h, int dmin, int nd, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> grain(0, 60);
  const int margin = nd + std::abs(dmin) + 4;
  cv::Mat scene(h, w + 2 * margin, CV_32FC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < scene.cols; ++x) scene.at<float>(y, x) = static_cast<float>((x * 5 + y * 3) % 180 + grain(rng));
  cv::Mat l(h, w, CV_32FC1), r(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int d = dmin + (x / 23 * 11 + y) % nd;
      l.at<float>(y, x) = scene.at<float>(y, x + margin);
      r.at<float>(y, x) = scene.at<float>(y, x + margin + d);
    }
  StereoFrame f;
  f.left.pixels = l;
  f.right.pixels = r;
  f.min_disparity = dmin;
  f.max_disparity = dmin + nd;
  return f;
}

struct ReferenceCase {
  int w, h, dmin, nd, paths;
};

// The textbook's disparities (left and right views) for the census volume of `frame`.
void TextbookDisparities(const StereoFrame& frame, const SgmOptions& so, const WtaOptions& wo, cv::Mat* left,
                         cv::Mat* right) {
  StereoFrame census = frame;
  census::CensusCostStage(census::CensusOptions{}).Run(Context{}, &census);
  const CostVolume& in = census.cost;
  const std::vector<int64_t> sums = testing::NaiveSgm(in, frame.left.pixels, so);
  CostVolume summed(in.width(), in.height(), in.min_disparity(), in.num_disparities(), CostType::kF32,
                    Polarity::kCost);
  for (size_t i = 0; i < sums.size(); ++i) summed.data<float>()[i] = static_cast<float>(sums[i]);
  *left = cv::Mat(in.height(), in.width(), CV_32FC1);
  *right = cv::Mat(in.height(), in.width(), CV_32FC1);
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x) {
      left->at<float>(y, x) = testing::NaivePick(summed, y, x, false, wo.uniqueness, wo.subpixel);
      right->at<float>(y, x) = testing::NaivePick(summed, y, x, true, wo.uniqueness, wo.subpixel);
    }
}

// SGM with P1 = 8, P2 = 77 (8-bit path costs with census 9x7) and `paths` paths.
SgmOptions PenaltiesWithPaths(int paths) {
  SgmOptions so;
  so.num_paths = paths;
  so.p1 = 8;
  so.p2 = 77;
  return so;
}

// Whether the fused kernel can run here (AVX2 or better); registers it with the Pipeline if so.
bool FusedKernelRuns() {
  if (static_cast<int>(ActiveSimd()) < static_cast<int>(SimdLevel::kAvx2)) return false;
  RegisterFusedKernels(&FusionRegistry::Global());
  return true;
}

// census > sgm > wta with the defaults of census and these options (the Pipeline fuses it).
Pipeline CensusSgmWta(const SgmOptions& so, const WtaOptions& wo) {
  Pipeline chain;
  chain.Add(std::make_unique<census::CensusCostStage>(census::CensusOptions{}));
  chain.Add(std::make_unique<SgmStage>(so));
  chain.Add(std::make_unique<WtaStage>(wo));
  return chain;
}

// The fused kernel's disparities (both views, 1 and 2 threads) for case c with these WTA
// options against the textbook's.
void ExpectFusedMatchesTextbook(const ReferenceCase& c, const WtaOptions& wo) {
  SCOPED_TRACE(std::to_string(c.w) + "x" + std::to_string(c.h) + " [" + std::to_string(c.dmin) + ", " +
               std::to_string(c.dmin + c.nd) + ") paths=" + std::to_string(c.paths));
  const StereoFrame input = RampPair(c.w, c.h, c.dmin, c.nd, static_cast<unsigned>(c.w + c.nd));
  const SgmOptions so = PenaltiesWithPaths(c.paths);
  cv::Mat left, right;
  TextbookDisparities(input, so, wo, &left, &right);
  Pipeline chain = CensusSgmWta(so, wo);
  for (int threads : {1, 2}) {
    StereoFrame fused = input;
    Context context;
    context.num_threads = threads;
    chain.Run(context, &fused);
    ASSERT_EQ(chain.timings().size(), 1u);
    ASSERT_TRUE(chain.timings()[0].fused);
    EXPECT_EQ(testing::Differences(fused.disparity.values, left), 0) << "left view, " << threads << " thread(s)";
    EXPECT_EQ(testing::Differences(fused.disparity_right.values, right), 0)
        << "right view, " << threads << " thread(s)";
    // Teeth: most pixels hold a number.
    EXPECT_GT(fused.disparity.Density(), 0.5);
  }
}

TEST(FusedReference, BothViewsMatchTheTextbookOnOddSizesAndEveryConstantChunkBody) {
  if (!FusedKernelRuns()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  // D = 128 / 256 / 512 are the 64-lane sweep's constant-chunk bodies; 100 a partial last chunk,
  // 37 less than one 64-lane chunk.
  const ReferenceCase cases[] = {{71, 23, -3, 37, 8},  {131, 19, -5, 100, 8}, {157, 17, 0, 128, 8},
                                 {157, 17, 2, 128, 4}, {301, 11, 0, 256, 8},  {533, 7, -1, 512, 8}};
  WtaOptions wo;
  wo.subpixel = Subpixel::kParabola;
  wo.right = true;
  for (const ReferenceCase& c : cases) ExpectFusedMatchesTextbook(c, wo);
}

// Rows of sums larger than 512 KiB (W x D rounded up to 32, uint16) with the plain WTA go through
// the second sweep part by part (the sums never held as a row, wta_row.h's RowWinnersByParts):
// odd widths that end in a partial part, a D with a partial 64-lane chunk, negative and positive
// minimum disparities, 4 and 8 paths, both views, 1 and 2 threads.
TEST(FusedReference, PlainWinnersOfRowsLargerThanL2MatchTheTextbook) {
  if (!FusedKernelRuns()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  const ReferenceCase cases[] = {{1061, 9, -3, 512, 8}, {2111, 8, 2, 250, 8}, {1093, 7, 0, 512, 4}};
  WtaOptions wo;
  wo.right = true;
  for (const ReferenceCase& c : cases) {
    ASSERT_GT(static_cast<size_t>(c.w) * ((c.nd + 31) / 32 * 32) * 2, size_t{1} << 19);  // fused_row_parts.h
    ExpectFusedMatchesTextbook(c, wo);
  }
}

// The bounded-memory form (checkpointed sweeps, blocks recomputed from their checkpoints) under a
// budget that gives blocks of a tenth to a quarter of the height, D = 128 and 256.
TEST(FusedReference, BoundedMemoryRunsMatchTheTextbook) {
  if (!FusedKernelRuns()) GTEST_SKIP() << "the fused kernel needs AVX2 (STEREO_SIMD or the CPU says no)";
  const ReferenceCase cases[] = {{131, 181, -2, 128, 8}, {263, 97, 0, 256, 8}};
  for (const ReferenceCase& c : cases) {
    SCOPED_TRACE(std::to_string(c.w) + "x" + std::to_string(c.h) + " D=" + std::to_string(c.nd));
    const SgmOptions so = PenaltiesWithPaths(c.paths);
    WtaOptions wo;
    wo.right = true;
    const StereoFrame input = RampPair(c.w, c.h, c.dmin, c.nd, static_cast<unsigned>(c.h + c.nd));
    cv::Mat left, right;
    TextbookDisparities(input, so, wo, &left, &right);
    Pipeline chain = CensusSgmWta(so, wo);
    // The smallest budget whose plan has blocks of at least a tenth of the height and fits.
    Context context;
    context.num_threads = 2;
    StereoFrame fused;
    int rows = 0;
    for (double budget = 1 << 16; budget < 1e9; budget *= 1.05) {
      context.max_memory_bytes = static_cast<size_t>(budget);
      rows = FusedBlockRows(context, census::CensusOptions{}, so, c.w, c.h, c.nd);
      if (rows < c.h / 10) continue;
      try {
        fused = input;
        chain.Run(context, &fused);
        break;
      } catch (const ResourceError&) {  // the plan does not fit this budget yet
      }
    }
    ASSERT_GE(rows, c.h / 10);
    ASSERT_LE(rows, c.h / 4);
    ASSERT_TRUE(chain.timings()[0].fused);
    EXPECT_EQ(testing::Differences(fused.disparity.values, left), 0) << "left view, blocks of " << rows << " rows";
    EXPECT_EQ(testing::Differences(fused.disparity_right.values, right), 0)
        << "right view, blocks of " << rows << " rows";
    EXPECT_GT(fused.disparity.Density(), 0.5);
  }
}

}  // namespace
}  // namespace stereo::aggregation
