// Hand-computed figures on tiny maps. Every expected value is derived in the comments.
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
const double kInf = std::numeric_limits<double>::infinity();

// GT (4x3) with one unknown pixel, and an estimate with two invalid pixels on known GT:
//   GT   10  10   10  10      est  10  10.5  11  12      err  0  0.5  1  2
//        20  20  NaN  20           23  NaN    5  20.25        3  inv  -  0.25
//        30  30   30  30           34  31.5  30  NaN          4  1.5  0  inv
// 11 known pixels, 9 valid estimates. Valid errors: 0 .5 1 2 3 .25 4 1.5 0, sum 12.25,
// squares sum 32.5625.
DisparityMap Gt() { return MapOf({{10, 10, 10, 10}, {20, 20, kNaN, 20}, {30, 30, 30, 30}}); }
DisparityMap Est() { return MapOf({{10, 10.5f, 11, 12}, {23, kNaN, 5, 20.25f}, {34, 31.5f, 30, kNaN}}); }

TEST(EvaluatePlain, FiguresOverValidEstimatesOnly) {
  MetricsOptions options;  // plain, thresholds 0.5 1 2 3 4
  const SceneMetrics m = Evaluate(Est(), Gt(), {}, options);
  const RegionMetrics& a = m.all;
  EXPECT_EQ(a.num_pixels, 11u);
  EXPECT_EQ(a.num_estimated, 9u);
  EXPECT_EQ(a.num_error_pixels, 9u);
  EXPECT_EQ(a.num_rate_pixels, 9u);
  EXPECT_NEAR(a.epe, 12.25 / 9, kTol);
  EXPECT_NEAR(a.rms, std::sqrt(32.5625 / 9), kTol);
  // > 0.5: 1 2 3 4 1.5 (0.5 itself is not bad) = 5; > 1: 4; > 2: 3 4 = 2; > 3: 4 = 1; > 4: 0.
  ASSERT_EQ(a.bad.size(), 5u);
  EXPECT_NEAR(a.bad[0], 100.0 * 5 / 9, kTol);
  EXPECT_NEAR(a.bad[1], 100.0 * 4 / 9, kTol);
  EXPECT_NEAR(a.bad[2], 100.0 * 2 / 9, kTol);
  EXPECT_NEAR(a.bad[3], 100.0 * 1 / 9, kTol);  // error 3 == threshold 3 is not bad
  EXPECT_NEAR(a.bad[4], 0.0, kTol);            // error 4 == threshold 4 is not bad
  // D1: 4 px at gt 30 (13%) yes; 3 px at gt 20: not > 3. 1 of 9.
  EXPECT_NEAR(a.d1, 100.0 / 9, kTol);
  EXPECT_NEAR(a.invalid, 100.0 * 2 / 11, kTol);
  EXPECT_NEAR(a.density, 100.0 * 9 / 11, kTol);
  // a90 over the 9 valid errors sorted 0 0 .25 .5 1 1.5 2 3 4: k = ceil(8.1) = 9 -> 4.
  EXPECT_EQ(a.a90, 4.0);
  EXPECT_FALSE(m.has_occlusion_mask);
  EXPECT_FALSE(m.has_object_map);
  EXPECT_EQ(m.nonoccluded.num_pixels, 0u);
  EXPECT_TRUE(std::isnan(m.nonoccluded.epe));
  // sparse_all = the same pixels as plain.
  EXPECT_NEAR(m.sparse_all.epe, a.epe, kTol);
  EXPECT_EQ(m.sparse_all.num_pixels, 9u);
  EXPECT_EQ(m.sparse_all.invalid, 0.0);
}

TEST(EvaluateMiddlebury, InvalidIsTotalBadButNotInAverageError) {
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  const RegionMetrics a = Evaluate(Est(), Gt(), {}, options).all;
  EXPECT_EQ(a.num_pixels, 11u);
  EXPECT_EQ(a.num_error_pixels, 9u);
  EXPECT_EQ(a.num_rate_pixels, 11u);
  EXPECT_NEAR(a.epe, 12.25 / 9, kTol);                 // avgerr over the valid estimates
  EXPECT_NEAR(a.rms, std::sqrt(32.5625 / 9), kTol);
  // Total bad = (bad + invalid) / all known: (5+2)/11, (4+2)/11, (2+2)/11, (1+2)/11, (0+2)/11.
  EXPECT_NEAR(a.bad[0], 100.0 * 7 / 11, kTol);
  EXPECT_NEAR(a.bad[1], 100.0 * 6 / 11, kTol);
  EXPECT_NEAR(a.bad[2], 100.0 * 4 / 11, kTol);
  EXPECT_NEAR(a.bad[3], 100.0 * 3 / 11, kTol);
  EXPECT_NEAR(a.bad[4], 100.0 * 2 / 11, kTol);
  EXPECT_NEAR(a.d1, 100.0 * 3 / 11, kTol);
  EXPECT_NEAR(a.invalid, 100.0 * 2 / 11, kTol);
  // a90: 11 errors, 2 of them infinite; k = ceil(9.9) = 10 -> the first INF.
  EXPECT_EQ(a.a90, kInf);
}

TEST(EvaluateMiddlebury, ClipsToZeroAndMaxDisparity) {
  //  GT  30   2   5  10     est  34  -3   5  NaN
  // max_disparity 25: 34 -> 25 (err 5), -3 -> 0 (err 2), 5 (err 0); NaN invalid.
  const DisparityMap gt = MapOf({{30, 2, 5, 10}});
  const DisparityMap est = MapOf({{34, -3, 5, kNaN}});
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  options.bad_thresholds = {2.0f};
  options.max_disparity = 25.0f;
  const RegionMetrics a = Evaluate(est, gt, {}, options).all;
  EXPECT_NEAR(a.epe, 7.0 / 3, kTol);
  EXPECT_NEAR(a.rms, std::sqrt(29.0 / 3), kTol);
  EXPECT_NEAR(a.bad[0], 100.0 * 2 / 4, kTol);  // err 5 bad, err 2 not (== 2), plus the invalid one
  // Without clipping: errors 4, 5, 0.
  options.max_disparity = 0.0f;
  const RegionMetrics b = Evaluate(est, gt, {}, options).all;
  EXPECT_NEAR(b.epe, 9.0 / 3, kTol);
  EXPECT_NEAR(b.bad[0], 100.0 * 3 / 4, kTol);
  // Clipping is Middlebury-only: plain sees the raw errors.
  options.semantics = Semantics::kPlain;
  options.max_disparity = 25.0f;
  EXPECT_NEAR(Evaluate(est, gt, {}, options).all.epe, 3.0, kTol);
}

TEST(EvaluateMiddlebury, ErrorScaleGivesFullResolutionPixels) {
  // A quarter-size (Q) map scored as the MiddEval3 website does: errors x4.
  //  GT  10   10    10   20     est  10.4  10.6  NaN  19
  // Q-pixel errors 0.4, 0.6, -, 1 -> full-resolution errors 1.6, 2.4, -, 4.
  const DisparityMap gt = MapOf({{10, 10, 10, 20}});
  const DisparityMap est = MapOf({{10.4f, 10.6f, kNaN, 19}});
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  options.bad_thresholds = {2.0f, 4.0f};
  options.error_scale = 4.0f;
  const RegionMetrics a = Evaluate(est, gt, {}, options).all;
  EXPECT_NEAR(a.bad[0], 100.0 * 3 / 4, 1e-4);  // 2.4 and 4 are > 2, plus the invalid pixel
  EXPECT_NEAR(a.bad[1], 100.0 * 1 / 4, 1e-4);  // 4 is not > 4: only the invalid pixel
  EXPECT_NEAR(a.epe, (1.6 + 2.4 + 4.0) / 3, 1e-5);
  EXPECT_NEAR(a.rms, std::sqrt((1.6 * 1.6 + 2.4 * 2.4 + 16.0) / 3), 1e-5);
  // At the evaluated resolution (scale 1) nothing is > 2.
  options.error_scale = 1.0f;
  EXPECT_NEAR(Evaluate(est, gt, {}, options).all.bad[0], 100.0 * 1 / 4, 1e-4);
  // D1's 5% test is scale-free: GT 40 vs 37.5 is 2.5 Q px = 10 full px, 6.25% -> an outlier at
  // x4, not at x1 (2.5 <= 3).
  options.semantics = Semantics::kKitti;
  EXPECT_NEAR(Evaluate(MapOf({{37.5f}}), MapOf({{40}}), {}, options).all.d1, 0.0, kTol);
  options.error_scale = 4.0f;
  EXPECT_NEAR(Evaluate(MapOf({{37.5f}}), MapOf({{40}}), {}, options).all.d1, 100.0, kTol);
}

TEST(EvaluateMiddlebury, RoundsEstimatesAfterClippingWhenIsint) {
  //  GT   3    3    3    7     est  2.6  2.5  3.4  9.7   (max_disparity 8)
  // rounded (after clipping 9.7 -> 8): 3, 3 (half away from zero), 3, 8 -> errors 0, 0, 0, 1.
  // Unrounded errors: 0.4, 0.5, 0.4, 1 (9.7 clipped to 8).
  const DisparityMap gt = MapOf({{3, 3, 3, 7}});
  const DisparityMap est = MapOf({{2.6f, 2.5f, 3.4f, 9.7f}});
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  options.bad_thresholds = {0.45f};
  options.max_disparity = 8.0f;
  options.round_estimates = true;
  const RegionMetrics a = Evaluate(est, gt, {}, options).all;
  EXPECT_NEAR(a.epe, 1.0 / 4, kTol);
  EXPECT_NEAR(a.bad[0], 100.0 * 1 / 4, kTol);
  options.round_estimates = false;
  const RegionMetrics b = Evaluate(est, gt, {}, options).all;
  EXPECT_NEAR(b.epe, (0.4 + 0.5 + 0.4 + 1.0) / 4, 1e-6);
  EXPECT_NEAR(b.bad[0], 100.0 * 2 / 4, kTol);  // 0.5 and 1
  // Rounding is Middlebury's rule only: plain ignores it.
  options.semantics = Semantics::kPlain;
  options.round_estimates = true;
  EXPECT_NEAR(Evaluate(est, gt, {}, options).all.epe, (0.4 + 0.5 + 0.4 + 2.7) / 4, 1e-6);
}

TEST(EvaluateA90, QuantileIsTheCeilNinetyPercentElement) {
  // 10 errors 0..9: k = 9 -> 8. 11 errors 0..10: k = ceil(9.9) = 10 -> 9.
  DisparityMap gt10(10, 1), est10(10, 1), gt11(11, 1), est11(11, 1);
  for (int x = 0; x < 11; ++x) {
    if (x < 10) { gt10.at(0, x) = 50; est10.at(0, x) = 50.0f + (x % 2 ? x : -x); }
    gt11.at(0, x) = 50;
    est11.at(0, x) = 50.0f + x;
  }
  MetricsOptions options;
  EXPECT_EQ(Evaluate(est10, gt10, {}, options).all.a90, 8.0);
  EXPECT_EQ(Evaluate(est11, gt11, {}, options).all.a90, 9.0);
  // Middlebury: one invalid among 10 -> errors 0..8 and INF; the 9th is 8 (finite).
  options.semantics = Semantics::kMiddlebury;
  est10.at(0, 9) = kNaN;
  EXPECT_EQ(Evaluate(est10, gt10, {}, options).all.a90, 8.0);
  est10.at(0, 0) = kNaN;  // two invalid: the 9th smallest is INF
  EXPECT_EQ(Evaluate(est10, gt10, {}, options).all.a90, kInf);
  // Plain ignores the invalid ones: errors 1..8, k = ceil(7.2) = 8 -> 8.
  options.semantics = Semantics::kPlain;
  EXPECT_EQ(Evaluate(est10, gt10, {}, options).all.a90, 8.0);
}

TEST(EvaluateD1, ThreePixelsAndFivePercentBothStrict) {
  //  gt 100, err 4.5: 4.5% -> no;  gt 100, err 6: yes;  gt 10, err 3: not > 3 -> no;
  //  gt 10, err 3.5: yes;  gt 80, err 4: exactly 5% -> no;  gt 0, err 3.25: relative INF -> yes.
  const DisparityMap gt = MapOf({{100, 100, 10, 10, 80, 0}});
  const DisparityMap est = MapOf({{104.5f, 94, 13, 6.5f, 84, 3.25f}});
  MetricsOptions options;
  options.bad_thresholds = {};
  const SceneMetrics m = Evaluate(est, gt, {}, options);
  EXPECT_NEAR(m.all.d1, 100.0 * 3 / 6, kTol);
  EXPECT_TRUE(m.all.bad.empty());
}

TEST(EvaluateKitti, InterpolatesThenScoresAllKnownPixels) {
  //  GT  100  100   10   10     est  104.5  106  13   13.5
  //       80  NaN   10  NaN            84      7  NaN   9
  //       50   50   50   50           NaN    NaN  50   51
  // Interpolation: (1,2) lies between 7 and 9 -> min = 7 (error 3, GT known even though the
  // neighbour (1,1) has no GT); row 2 starts with an invalid run -> first valid value 50.
  // Errors on the 10 known pixels: 4.5 6 3 3.5 | 4 3 | 0 0 0 1; sum 25; squares 103.5.
  // D1: 6 @100 and 3.5 @10 -> 2; 4.5 @100 is 4.5%, 4 @80 is exactly 5%, 3 is not > 3.
  const DisparityMap gt = MapOf({{100, 100, 10, 10}, {80, kNaN, 10, kNaN}, {50, 50, 50, 50}});
  const DisparityMap est = MapOf({{104.5f, 106, 13, 13.5f}, {84, 7, kNaN, 9}, {kNaN, kNaN, 50, 51}});
  EvaluationMasks masks;
  // Occluded: (0,1), (2,0), (2,1). Foreground: row 0.
  masks.nonoccluded = MaskOf({{255, 128, 255, 255}, {255, 255, 255, 255}, {0, 128, 255, 255}});
  masks.object_map = MaskOf({{1, 7, 255, 1}, {0, 0, 0, 0}, {0, 0, 0, 0}});
  MetricsOptions options;
  options.semantics = Semantics::kKitti;
  options.bad_thresholds = {3.0f};
  options.max_disparity = 20.0f;  // ignored by KITTI
  const SceneMetrics m = Evaluate(est, gt, masks, options);
  ASSERT_TRUE(m.has_occlusion_mask);
  ASSERT_TRUE(m.has_object_map);

  EXPECT_EQ(m.all.num_pixels, 10u);
  EXPECT_EQ(m.all.num_error_pixels, 10u);
  EXPECT_NEAR(m.all.epe, 2.5, kTol);
  EXPECT_NEAR(m.all.rms, std::sqrt(10.35), kTol);
  EXPECT_NEAR(m.all.d1, 20.0, kTol);
  EXPECT_NEAR(m.all.bad[0], 40.0, kTol);      // > 3: 4.5 6 3.5 4
  EXPECT_EQ(m.all.a90, 4.5);                  // sorted 0 0 0 1 3 3 3.5 4 4.5 6, k = 9
  EXPECT_NEAR(m.all.invalid, 30.0, kTol);     // (1,2) (2,0) (2,1) were invalid originally
  EXPECT_NEAR(m.all.density, 70.0, kTol);

  // Only originally valid: 4.5 6 3 3.5 4 0 1 -> sum 22 over 7, D1 2 of 7, bad3 4 of 7.
  EXPECT_EQ(m.sparse_all.num_pixels, 7u);
  EXPECT_NEAR(m.sparse_all.epe, 22.0 / 7, kTol);
  EXPECT_NEAR(m.sparse_all.d1, 200.0 / 7, kTol);
  EXPECT_NEAR(m.sparse_all.bad[0], 400.0 / 7, kTol);
  EXPECT_NEAR(m.sparse_all.density, 100.0, kTol);

  // Non-occluded: 4.5 3 3.5 | 4 3 | 0 1 -> 7 pixels, sum 19, D1 1 (3.5 @10).
  EXPECT_EQ(m.nonoccluded.num_pixels, 7u);
  EXPECT_NEAR(m.nonoccluded.epe, 19.0 / 7, kTol);
  EXPECT_NEAR(m.nonoccluded.d1, 100.0 / 7, kTol);
  EXPECT_NEAR(m.nonoccluded.invalid, 100.0 / 7, kTol);  // (1,2)
  // Occluded: 6 | 0 0 (the two interpolated ones; mask value 0 counts as occluded too).
  EXPECT_EQ(m.occluded.num_pixels, 3u);
  EXPECT_NEAR(m.occluded.epe, 2.0, kTol);
  EXPECT_NEAR(m.occluded.d1, 100.0 / 3, kTol);
  EXPECT_NEAR(m.occluded.invalid, 200.0 / 3, kTol);
  // Sparse non-occluded: 4.5 3 3.5 4 0 1 (not the interpolated (1,2)) -> sum 16 over 6.
  EXPECT_EQ(m.sparse_nonoccluded.num_pixels, 6u);
  EXPECT_NEAR(m.sparse_nonoccluded.epe, 16.0 / 6, kTol);

  // Foreground (row 0): 4.5 6 3 3.5 -> 4.25, D1 2 of 4. Background: 4 3 0 0 0 1 -> 8/6, D1 0.
  EXPECT_EQ(m.foreground.num_pixels, 4u);
  EXPECT_NEAR(m.foreground.epe, 4.25, kTol);
  EXPECT_NEAR(m.foreground.d1, 50.0, kTol);
  EXPECT_EQ(m.background.num_pixels, 6u);
  EXPECT_NEAR(m.background.epe, 8.0 / 6, kTol);
  EXPECT_NEAR(m.background.d1, 0.0, kTol);
  EXPECT_NEAR(m.background.invalid, 50.0, kTol);  // (1,2) (2,0) (2,1) of 6
}

TEST(EvaluateMasks, NonoccludedSplitForMiddlebury) {
  // Same maps as Gt()/Est(); column 0 occluded (mask 128).
  //   occ: errors 0 (y0), 3 (y1), 4 (y2): epe 7/3, bad1 2/3, invalid 0
  //   noc: 0.5 1 2 | inv 0.25 | 1.5 0 inv: 8 known, 6 valid, sum 5.25; bad1: 2 and 1.5 + 2 invalid
  EvaluationMasks masks;
  masks.nonoccluded = MaskOf({{128, 255, 255, 255}, {128, 255, 255, 255}, {128, 255, 255, 255}});
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  options.bad_thresholds = {1.0f};
  const SceneMetrics m = Evaluate(Est(), Gt(), masks, options);
  EXPECT_EQ(m.occluded.num_pixels, 3u);
  EXPECT_NEAR(m.occluded.epe, 7.0 / 3, kTol);
  EXPECT_NEAR(m.occluded.bad[0], 200.0 / 3, kTol);
  EXPECT_NEAR(m.occluded.invalid, 0.0, kTol);
  EXPECT_EQ(m.nonoccluded.num_pixels, 8u);
  EXPECT_EQ(m.nonoccluded.num_estimated, 6u);
  EXPECT_NEAR(m.nonoccluded.epe, 5.25 / 6, kTol);
  EXPECT_NEAR(m.nonoccluded.bad[0], 100.0 * 4 / 8, kTol);
  EXPECT_NEAR(m.nonoccluded.invalid, 100.0 * 2 / 8, kTol);
  EXPECT_NEAR(m.nonoccluded.density, 100.0 * 6 / 8, kTol);
  EXPECT_EQ(m.sparse_nonoccluded.num_pixels, 6u);
  EXPECT_NEAR(m.sparse_nonoccluded.bad[0], 100.0 * 2 / 6, kTol);
  EXPECT_FALSE(m.has_object_map);
  EXPECT_EQ(m.foreground.num_pixels, 0u);
}

TEST(EvaluateMiddlebury, AllInvalidRegionHasNanAverageError) {
  const DisparityMap gt = MapOf({{1, 2}});
  const DisparityMap est = MapOf({{kNaN, kNaN}});
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  const RegionMetrics a = Evaluate(est, gt, {}, options).all;
  EXPECT_TRUE(std::isnan(a.epe));
  EXPECT_NEAR(a.bad[0], 100.0, kTol);
  EXPECT_NEAR(a.invalid, 100.0, kTol);
  EXPECT_EQ(a.a90, kInf);
  // No known GT at all: every figure NaN, no pixels.
  const RegionMetrics none = Evaluate(est, MapOf({{kNaN, kNaN}}), {}, options).all;
  EXPECT_EQ(none.num_pixels, 0u);
  EXPECT_TRUE(std::isnan(none.bad[0]));
  EXPECT_TRUE(std::isnan(none.density));
}

TEST(EvaluateValidation, RejectsBadInputs) {
  MetricsOptions options;
  std::string error;
  EXPECT_TRUE(options.IsValid(&error));
  const DisparityMap gt = Gt(), est = Est();
  EXPECT_THROW(Evaluate(MapOf({{1, 2}}), gt, {}, options), InvalidArgument);
  EXPECT_THROW(Evaluate(est, DisparityMap(), {}, options), InvalidArgument);
  EvaluationMasks wrong_size;
  wrong_size.nonoccluded = cv::Mat(2, 2, CV_8UC1, cv::Scalar(255));
  EXPECT_THROW(Evaluate(est, gt, wrong_size, options), InvalidArgument);
  EvaluationMasks wrong_type;
  wrong_type.object_map = cv::Mat(3, 4, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW(Evaluate(est, gt, wrong_type, options), InvalidArgument);
  EvaluationMasks noc_gt_without_mask;  // a nonoccluded GT needs the mask it belongs to
  noc_gt_without_mask.nonoccluded_ground_truth = gt;
  EXPECT_THROW(Evaluate(est, gt, noc_gt_without_mask, options), InvalidArgument);
  EvaluationMasks noc_gt_wrong_size;
  noc_gt_wrong_size.nonoccluded = cv::Mat(3, 4, CV_8UC1, cv::Scalar(255));
  noc_gt_wrong_size.nonoccluded_ground_truth = MapOf({{1, 2}});
  EXPECT_THROW(Evaluate(est, gt, noc_gt_wrong_size, options), InvalidArgument);
  options.bad_thresholds = {1.0f, 0.0f};
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("0"), std::string::npos);
  EXPECT_THROW(Evaluate(est, gt, {}, options), InvalidArgument);
  options.bad_thresholds = {1.0f};
  options.max_disparity = -1.0f;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("max_disparity"), std::string::npos);
  options.max_disparity = 0.0f;
  for (float bad_scale : {0.0f, -4.0f, INFINITY, NAN}) {
    options.error_scale = bad_scale;
    EXPECT_FALSE(options.IsValid(&error)) << bad_scale;
    EXPECT_NE(error.find("error_scale"), std::string::npos);
  }
  EXPECT_THROW(Evaluate(est, gt, {}, options), InvalidArgument);
}

TEST(Semantics, NamesRoundTrip) {
  for (Semantics s : {Semantics::kMiddlebury, Semantics::kKitti, Semantics::kPlain}) {
    EXPECT_EQ(ParseSemantics(SemanticsName(s)), s);
  }
  EXPECT_THROW(ParseSemantics("eth3d"), InvalidArgument);
}

}  // namespace
}  // namespace stereo::metrics
