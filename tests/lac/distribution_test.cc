// to_logits and regress (modules/refine) against the nn ops they mirror (Softmax +
// DisparityRegression in float64), and `census > sgm > to_logits > regress` as a pipeline.
#include <cmath>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/core/spec.h"
#include "stereo/nn/ops.h"
#include "stereo/refine/distribution.h"
#include "stereo/stages/builtin.h"

namespace stereo::refine {
namespace {

CostVolume RandomCost(int w, int h, int min_d, int d, uint64_t seed) {
  CostVolume v(w, h, min_d, d, CostType::kU16, Polarity::kCost);
  cv::RNG rng(seed);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < d; ++k) v.at<uint16_t>(y, x, k) = static_cast<uint16_t>(rng.uniform(0, 40));
  return v;
}

TEST(Regress, EqualsSoftmaxAndDisparityRegressionOfTheNnEngine) {
  const int w = 7, h = 5, d = 13, min_d = -3;
  const CostVolume logits = ToLogits(RandomCost(w, h, min_d, d, 3), 4.0f);
  // N x D x H x W float64 copy of the logits.
  std::vector<double> values(static_cast<size_t>(d * h * w));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < d; ++k) values[(k * h + y) * w + x] = logits.at<float>(y, x, k);
  const nn::Tensor t = nn::Tensor::FromVector(values, {1, d, h, w});
  for (int window : {0, 2, 5}) {
    const DisparityMap ours = RegressDistribution(logits, window);
    const nn::Tensor reference = nn::DisparityRegression(nn::Softmax(t, 1), window);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        EXPECT_NEAR(ours.at(y, x), min_d + reference.Get(y * w + x), 1e-5) << window << " at " << x << "," << y;
        const float c = ours.confidence.at<float>(y, x);
        EXPECT_TRUE(c > 0.0f && c <= 1.0f);
        if (window == 0) {
          EXPECT_EQ(c, 1.0f);
        }
      }
  }
}

TEST(ToLogits, NegatesCostsDividesByTheTemperatureAndKeepsSimilarities) {
  CostVolume cost(2, 1, 0, 3, CostType::kF32, Polarity::kCost);
  for (int k = 0; k < 3; ++k) cost.at<float>(0, 1, k) = static_cast<float>(k * 2);
  const CostVolume l = ToLogits(cost, 2.0f);
  EXPECT_EQ(l.polarity(), Polarity::kSimilarity);
  EXPECT_FLOAT_EQ(l.at<float>(0, 1, 2), -2.0f);
  const CostVolume again = ToLogits(l, 0.5f);
  EXPECT_FLOAT_EQ(again.at<float>(0, 1, 2), -4.0f);
  EXPECT_THROW(RegressDistribution(cost, 5), InvalidArgument);  // costs, not logits
  std::string error;
  EXPECT_FALSE(ToLogitsOptions{0.0f}.IsValid(&error));
  EXPECT_FALSE(RegressOptions{65}.IsValid(&error));
}

TEST(Regress, RunsAfterSgmInAPipelineSpec) {
  RegisterBuiltinStages();
  Pipeline pipeline = BuildPipeline(ParsePipelineSpec("census > sgm > to_logits(t=8) > regress(window=3)"),
                                    StageRegistry::Global());
  StereoFrame frame;
  cv::Mat left(24, 40, CV_8UC1), right(24, 40, CV_8UC1);
  cv::RNG rng(5);
  rng.fill(left, cv::RNG::UNIFORM, 0, 256);
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 40; ++x) right.at<uint8_t>(y, x) = left.at<uint8_t>(y, std::min(39, x + 4));
  frame.left = Image::FromMat(left, "left");
  frame.right = Image::FromMat(right, "right");
  frame.max_disparity = 12;
  pipeline.Run(Context{}, &frame);
  int near = 0;
  for (int y = 4; y < 20; ++y)
    for (int x = 12; x < 36; ++x) near += std::fabs(frame.disparity.at(y, x) - 4.0f) < 0.5f;
  EXPECT_GT(near, 16 * 24 * 9 / 10);  // a shift of 4 px is recovered almost everywhere
}

}  // namespace
}  // namespace stereo::refine
