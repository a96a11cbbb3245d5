// The `sgm` preset run one stage at a time, every intermediate compared with a chained naive
// reference: each reference step is fed the previous *reference* output, so a stage that drifts
// is caught at the first intermediate that differs, and the whole chain never borrows a value
// from the code under test. Finally the result is scored against the synthetic ground truth.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "census_reference.h"  // tests/census
#include "refine_reference.h"  // tests/refine
#include "sgm_reference.h"     // tests/aggregation
#include "stereo/aggregation/sgm.h"
#include "stereo/aggregation/wta.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/context.h"
#include "stereo/core/frame.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/refine/fill.h"
#include "stereo/refine/lr_check.h"
#include "stereo/refine/median.h"
#include "stereo/stages/builtin.h"
#include "wta_reference.h"     // tests/aggregation

namespace stereo {
namespace {

// Odd sizes, a negative minimum and an odd number of disparities: [-3, 20), 23 disparities.
constexpr int kWidth = 131, kHeight = 97, kMinDisparity = -3, kNumDisparities = 23;
// Tolerance for the float disparities. The WTA test allows 1e-5 between the float stage and the
// double-precision reference, but on this scene the whole chain is bit-exact (measured), so any
// change to a stage's arithmetic shows up here: exact, NaN equal to NaN.
constexpr float kTolerance = 0.0f;
// bad-1 on non-occluded pixels: measured 0.0262 for the preset (seed 7). Parabola WTA straight on
// the census volume scores 0.126 on the same scene, so the bound fails if aggregation or
// refinement stop helping, while leaving ~2x margin for legitimate changes.
constexpr double kMaxBad1 = 0.05;

datasets::SyntheticPair Scene() {
  datasets::SyntheticOptions o;
  o.width = kWidth;
  o.height = kHeight;
  o.background_disparity = 3.0f;
  o.max_disparity = 17.0f;
  o.num_objects = 4;
  o.integer_disparities = false;  // slanted surfaces, real-valued GT: sub-pixel WTA matters
  o.noise_sigma = 8.0f;           // enough noise that raw census WTA is clearly worse than SGM
  o.seed = 7;
  return datasets::MakeSyntheticPair(o);
}

// NaN-aware comparison of two CV_32FC1 maps: same validity, values within `tolerance`.
::testing::AssertionResult SameDisparities(const cv::Mat& got, const cv::Mat& want,
                                           float tolerance, const char* what) {
  if (got.size() != want.size() || got.type() != CV_32FC1 || want.type() != CV_32FC1) {
    return ::testing::AssertionFailure() << what << ": size or type differs";
  }
  int differences = 0, valid = 0;
  std::string first;
  for (int y = 0; y < got.rows; ++y) {
    for (int x = 0; x < got.cols; ++x) {
      const float g = got.at<float>(y, x), w = want.at<float>(y, x);
      const bool same = std::isnan(g) ? std::isnan(w) : (!std::isnan(w) && std::fabs(g - w) <= tolerance);
      valid += std::isnan(w) ? 0 : 1;
      if (!same && differences++ == 0) {
        first = "(" + std::to_string(x) + "," + std::to_string(y) + "): got " + std::to_string(g) +
                " want " + std::to_string(w);
      }
    }
  }
  if (differences > 0) {
    return ::testing::AssertionFailure() << what << ": " << differences << " pixels differ, first "
                                         << first;
  }
  if (valid == 0) return ::testing::AssertionFailure() << what << ": no valid pixel to compare";
  return ::testing::AssertionSuccess();
}

// The preset's stages as written in its spec, created through the global registry.
struct PresetStages {
  PipelineSpec spec;
  std::vector<std::unique_ptr<Stage>> stages;
};

PresetStages SgmPreset() {
  RegisterBuiltinStages();
  PresetStages p;
  p.spec = ResolvePipelineSpec("sgm");
  for (const StageSpec& s : p.spec.stages) {
    p.stages.push_back(StageRegistry::Global().Create(s.name, s.options));
  }
  return p;
}

template <typename Options>
Options OptionsOf(const PresetStages& p, size_t index) {
  return StageRegistry::BuildOptions<Options>(p.spec.stages[index].name, p.spec.stages[index].options);
}

TEST(SgmPresetChain, EveryIntermediateMatchesTheChainedReference) {
  const PresetStages preset = SgmPreset();
  // The chain below is written for exactly these stages; a changed preset must update this test.
  std::vector<std::string> names;
  for (const StageSpec& s : preset.spec.stages) names.push_back(s.name);
  ASSERT_EQ(names, (std::vector<std::string>{"census", "sgm", "wta", "lr_check", "fill", "median"}))
      << preset.spec.text;
  const auto census_o = OptionsOf<census::CensusOptions>(preset, 0);
  const auto sgm_o = OptionsOf<aggregation::SgmOptions>(preset, 1);
  const auto wta_o = OptionsOf<aggregation::WtaOptions>(preset, 2);
  const auto lr_o = OptionsOf<refine::LrCheckOptions>(preset, 3);
  const auto fill_o = OptionsOf<refine::FillOptions>(preset, 4);
  const auto median_o = OptionsOf<refine::MedianOptions>(preset, 5);
  ASSERT_TRUE(wta_o.right) << "lr_check needs the right view";

  const datasets::SyntheticPair pair = Scene();
  ASSERT_LE(pair.max_disparity, kMinDisparity + kNumDisparities);
  StereoFrame frame;
  frame.left = pair.left;
  frame.right = pair.right;
  frame.min_disparity = kMinDisparity;
  frame.max_disparity = kMinDisparity + kNumDisparities;
  const Context context;

  // 1. census: uint8 Hamming volume, exact.
  preset.stages[0]->Run(context, &frame);
  const std::vector<uint8_t> ref_census = census::testing::NaiveHamming(
      pair.left, pair.right, kMinDisparity, kNumDisparities, census_o.window_w, census_o.window_h,
      false);
  ASSERT_EQ(frame.cost.type(), CostType::kU8);
  ASSERT_EQ(frame.cost.num_elements(), ref_census.size());
  ASSERT_EQ(frame.cost.min_disparity(), kMinDisparity);
  CostVolume ref_cost(kWidth, kHeight, kMinDisparity, kNumDisparities, CostType::kU8, Polarity::kCost);
  size_t census_diff = 0;
  for (size_t i = 0; i < ref_census.size(); ++i) {
    ref_cost.data<uint8_t>()[i] = ref_census[i];
    census_diff += frame.cost.data<uint8_t>()[i] != ref_census[i];
  }
  EXPECT_EQ(census_diff, 0u) << "census volume";
  // No Hamming distance exceeds the descriptor length, and census says so (sgm's Cmax).
  const int census_bits = census_o.window_w * census_o.window_h - 1;
  EXPECT_EQ(frame.cost.cost_bound(), census_bits);
  ref_cost.set_cost_bound(census_bits);

  // 2. sgm on the reference census volume: exact integer sums (uint16 for uint8 input, 8 paths
  // and P2 <= 7936, by the rules of sgm.h).
  preset.stages[1]->Run(context, &frame);
  const std::vector<int64_t> ref_sgm = aggregation::testing::NaiveSgm(ref_cost, pair.left.Gray(), sgm_o);
  ASSERT_EQ(frame.cost.type(), CostType::kU16);
  ASSERT_EQ(frame.cost.num_elements(), ref_sgm.size());
  ASSERT_EQ(frame.cost.min_disparity(), kMinDisparity);
  CostVolume ref_aggregated(kWidth, kHeight, kMinDisparity, kNumDisparities, CostType::kU16,
                            Polarity::kCost);
  size_t sgm_diff = 0;
  int64_t sgm_max = 0;
  for (size_t i = 0; i < ref_sgm.size(); ++i) {
    ASSERT_LE(ref_sgm[i], 65535);
    ref_aggregated.data<uint16_t>()[i] = static_cast<uint16_t>(ref_sgm[i]);
    sgm_diff += frame.cost.data<uint16_t>()[i] != ref_sgm[i];
    sgm_max = std::max(sgm_max, ref_sgm[i]);
  }
  EXPECT_EQ(sgm_diff, 0u) << "sgm volume";
  EXPECT_GT(sgm_max, 0);

  // 3. wta, both views, on the reference aggregated volume.
  preset.stages[2]->Run(context, &frame);
  cv::Mat ref_left(kHeight, kWidth, CV_32FC1), ref_right(kHeight, kWidth, CV_32FC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      ref_left.at<float>(y, x) = aggregation::testing::NaivePick(
          ref_aggregated, y, x, false, wta_o.uniqueness, wta_o.subpixel);
      ref_right.at<float>(y, x) = aggregation::testing::NaivePick(
          ref_aggregated, y, x, true, wta_o.uniqueness, wta_o.subpixel);
    }
  }
  EXPECT_TRUE(SameDisparities(frame.disparity.values, ref_left, kTolerance, "wta left"));
  EXPECT_TRUE(SameDisparities(frame.disparity_right.values, ref_right, kTolerance, "wta right"));

  // 4. lr_check on the reference WTA maps: values and outlier classes.
  preset.stages[3]->Run(context, &frame);
  cv::Mat ref_checked = ref_left.clone(), ref_classes;
  refine::testing::ReferenceLrCheck(lr_o.max_diff, ref_right, kMinDisparity,
                                    kMinDisparity + kNumDisparities, &ref_checked, &ref_classes);
  EXPECT_TRUE(SameDisparities(frame.disparity.values, ref_checked, kTolerance, "lr_check"));
  ASSERT_EQ(frame.outliers.type(), CV_8UC1);
  ASSERT_EQ(frame.outliers.size(), ref_classes.size());
  EXPECT_EQ(cv::countNonZero(frame.outliers != ref_classes), 0) << "lr_check classes";
  // The scene has real occlusions and the check must find both kinds of outlier.
  EXPECT_GT(cv::countNonZero(ref_classes == kOcclusion), 50);
  EXPECT_GT(cv::countNonZero(ref_classes == kMismatch), 0);
  EXPECT_GT(cv::countNonZero(ref_classes == kConsistent), kWidth * kHeight * 8 / 10);

  // 5. fill on the reference checked map, guided by the left image.
  preset.stages[4]->Run(context, &frame);
  const cv::Mat ref_filled = refine::testing::ReferenceFill(fill_o, pair.left.pixels, ref_classes,
                                                            ref_checked);
  EXPECT_TRUE(SameDisparities(frame.disparity.values, ref_filled, kTolerance, "fill"));

  // 6. median on the reference filled map.
  preset.stages[5]->Run(context, &frame);
  const cv::Mat ref_median =
      refine::testing::ReferenceMedian(median_o.kernel, median_o.fill_holes, ref_filled);
  EXPECT_TRUE(SameDisparities(frame.disparity.values, ref_median, kTolerance, "median"));

  // Usefulness: bad-1 (|d - GT| > 1, or no value) over the non-occluded pixels.
  int bad = 0, counted = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      if (pair.nonoccluded.at<uint8_t>(y, x) == 0) continue;
      const float d = frame.disparity.values.at<float>(y, x);
      ++counted;
      bad += (std::isnan(d) || std::fabs(d - pair.ground_truth.values.at<float>(y, x)) > 1.0f) ? 1 : 0;
    }
  }
  ASSERT_GT(counted, kWidth * kHeight / 2);
  const double bad1 = static_cast<double>(bad) / counted;
  RecordProperty("bad1_nonoccluded", std::to_string(bad1));
  EXPECT_LT(bad1, kMaxBad1) << bad << " of " << counted << " non-occluded pixels are bad";

  // Running the preset as one Pipeline gives the same map as running its stages one by one.
  StereoFrame whole;
  whole.left = pair.left;
  whole.right = pair.right;
  whole.min_disparity = kMinDisparity;
  whole.max_disparity = kMinDisparity + kNumDisparities;
  BuildPipeline(preset.spec, StageRegistry::Global()).Run(context, &whole);
  EXPECT_TRUE(SameDisparities(whole.disparity.values, frame.disparity.values, 0.0f, "pipeline"));
}

}  // namespace
}  // namespace stereo
