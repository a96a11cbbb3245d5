#include <cmath>

#include <gtest/gtest.h>

#include "metrics_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

using testing::kNaN;
using testing::MapOf;
using testing::MaskOf;

constexpr double kTol = 1e-9;

// Scene A: GT 1 1, est 2 1 -> errors 1 0: epe 0.5, rms sqrt(0.5), bad0.5 50%, a90 (k=2) 1.
// Scene B: GT 0 0 0 0, est 3 3 3 NaN (plain) -> errors 3 3 3: epe 3, rms 3, bad0.5 100%,
//          invalid 25%, a90 (k=3) 3. D1 0 everywhere (3 is not > 3).
std::vector<SceneMetrics> TwoScenes(bool mask_on_a) {
  MetricsOptions options;
  options.bad_thresholds = {0.5f};
  EvaluationMasks masks_a;
  if (mask_on_a) masks_a.nonoccluded = MaskOf({{255, 0}});  // noc: error 1; occ: error 0
  return {Evaluate(MapOf({{2, 1}}), MapOf({{1, 1}}), masks_a, options),
          Evaluate(MapOf({{3, 3, 3, kNaN}}), MapOf({{0, 0, 0, 0}}), {}, options)};
}

TEST(Aggregate, MeanOfPerSceneFigures) {
  const SceneMetrics mean = MeanOverScenes(TwoScenes(false));
  EXPECT_EQ(mean.num_scenes, 2u);
  EXPECT_EQ(mean.all.num_pixels, 6u);
  EXPECT_EQ(mean.all.num_estimated, 5u);
  EXPECT_NEAR(mean.all.epe, (0.5 + 3.0) / 2, kTol);
  EXPECT_NEAR(mean.all.rms, (std::sqrt(0.5) + 3.0) / 2, kTol);
  EXPECT_NEAR(mean.all.bad[0], 75.0, kTol);
  EXPECT_NEAR(mean.all.invalid, 12.5, kTol);
  EXPECT_NEAR(mean.all.density, 87.5, kTol);
  EXPECT_NEAR(mean.all.a90, 2.0, kTol);
  EXPECT_NEAR(mean.all.d1, 0.0, kTol);
}

TEST(Aggregate, PixelWeightedPoolsAsOneImage) {
  const SceneMetrics pooled = PixelWeightedOverScenes(TwoScenes(false));
  // epe: (1 + 9) / 5 valid; rms: sqrt((1 + 27) / 5); bad0.5: (1 + 3) / 5; invalid: 1 / 6.
  EXPECT_NEAR(pooled.all.epe, 2.0, kTol);
  EXPECT_NEAR(pooled.all.rms, std::sqrt(28.0 / 5), kTol);
  EXPECT_NEAR(pooled.all.bad[0], 80.0, kTol);
  EXPECT_NEAR(pooled.all.invalid, 100.0 / 6, kTol);
  EXPECT_NEAR(pooled.all.density, 500.0 / 6, kTol);
  // a90: num_pixels-weighted mean of 1 (2 px) and 3 (4 px) = 14 / 6.
  EXPECT_NEAR(pooled.all.a90, 14.0 / 6, kTol);
}

TEST(Aggregate, RegionsOnlyAverageOverScenesThatHaveThem) {
  const std::vector<SceneMetrics> scenes = TwoScenes(true);
  const SceneMetrics mean = MeanOverScenes(scenes);
  EXPECT_TRUE(mean.has_occlusion_mask);
  EXPECT_FALSE(mean.has_object_map);
  // Only scene A has a mask: noc = its one pixel with error 1, occ = the one with error 0.
  EXPECT_EQ(mean.nonoccluded.num_pixels, 1u);
  EXPECT_NEAR(mean.nonoccluded.epe, 1.0, kTol);
  EXPECT_NEAR(mean.occluded.epe, 0.0, kTol);
  EXPECT_NEAR(PixelWeightedOverScenes(scenes).nonoccluded.bad[0], 100.0, kTol);
  EXPECT_TRUE(std::isnan(mean.foreground.epe));
  const std::vector<Region> regions = AvailableRegions(mean);
  const std::vector<Region> expected = {Region::kAll, Region::kNonoccluded, Region::kOccluded,
                                        Region::kSparseAll, Region::kSparseNonoccluded};
  EXPECT_EQ(regions, expected);
}

TEST(Aggregate, RejectsEmptyAndMixedThresholds) {
  EXPECT_THROW(MeanOverScenes({}), InvalidArgument);
  std::vector<SceneMetrics> scenes = TwoScenes(false);
  MetricsOptions other;
  other.bad_thresholds = {1.0f, 2.0f};
  scenes.push_back(Evaluate(MapOf({{1}}), MapOf({{1}}), {}, other));
  EXPECT_THROW(PixelWeightedOverScenes(scenes), InvalidArgument);
}

TEST(Aggregate, AggregatingOneSceneIsIdentity) {
  const SceneMetrics one = TwoScenes(false)[1];
  for (const SceneMetrics& agg : {MeanOverScenes({one}), PixelWeightedOverScenes({one})}) {
    EXPECT_NEAR(agg.all.epe, one.all.epe, kTol);
    EXPECT_NEAR(agg.all.rms, one.all.rms, kTol);
    EXPECT_NEAR(agg.all.bad[0], one.all.bad[0], kTol);
    EXPECT_EQ(agg.all.num_pixels, one.all.num_pixels);
  }
}

TEST(TableColumns, NamesMatchValues) {
  const std::vector<std::string> names = MetricNames({0.5f, 1.0f, 2.0f});
  const std::vector<std::string> expected = {"epe", "rms", "a90", "bad0.5", "bad1", "bad2", "d1", "invalid", "density"};
  EXPECT_EQ(names, expected);
  RegionMetrics r;
  r.epe = 1; r.rms = 2; r.a90 = 3; r.bad = {4, 5, 6}; r.d1 = 7; r.invalid = 8; r.density = 9;
  const std::vector<double> values = MetricValues(r);
  ASSERT_EQ(values.size(), names.size());
  for (size_t i = 0; i < values.size(); ++i) EXPECT_EQ(values[i], static_cast<double>(i + 1));
  EXPECT_STREQ(RegionName(Region::kNonoccluded), "noc");
  EXPECT_STREQ(RegionName(Region::kSparseAll), "sparse_all");
}

}  // namespace
}  // namespace stereo::metrics
