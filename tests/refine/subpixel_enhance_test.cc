#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/refine/subpixel_enhance.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

using testing::SameMap;

cv::Mat ReferenceSubpixel(const CostVolume& cost, const cv::Mat& in) {
  cv::Mat out = in.clone();
  for (int y = 0; y < in.rows; ++y) {
    for (int x = 0; x < in.cols; ++x) {
      const float d = in.at<float>(y, x);
      if (std::isnan(d)) continue;
      const int k = static_cast<int>(std::round(d)) - cost.min_disparity();
      if (k < 1 || k > cost.num_disparities() - 2) continue;
      const double a = cost.Get(y, x, k - 1), b = cost.Get(y, x, k), c = cost.Get(y, x, k + 1);
      const double denom = a + c - 2 * b;
      if (cost.polarity() == Polarity::kCost ? denom <= 0 : denom >= 0) continue;
      double offset = (a - c) / (2 * denom);
      offset = std::max(-0.5, std::min(0.5, offset));
      out.at<float>(y, x) = static_cast<float>(cost.min_disparity() + k + offset);
    }
  }
  return out;
}

TEST(SubpixelEnhance, RecoversTheVertexOfAParabola) {
  for (Polarity polarity : {Polarity::kCost, Polarity::kSimilarity}) {
    CostVolume cost(4, 1, -2, 9, CostType::kF32, polarity);
    const float sign = polarity == Polarity::kCost ? 1.0f : -1.0f;
    for (int x = 0; x < 4; ++x)
      for (int k = 0; k < 9; ++k) {
        const float d = static_cast<float>(k - 2);
        cost.at<float>(0, x, k) = sign * (d - 3.3f) * (d - 3.3f);
      }
    cost.at<float>(0, 3, 5) = cost.at<float>(0, 3, 6) = cost.at<float>(0, 3, 7) = 0.0f;  // flat
    cv::Mat d(1, 4, CV_32FC1);
    d.at<float>(0, 0) = 3.0f;   // WTA result: refined to 3.3
    d.at<float>(0, 1) = -2.0f;  // lowest disparity: no left neighbour, unchanged
    d.at<float>(0, 2) = NAN;    // stays NaN
    d.at<float>(0, 3) = 4.0f;   // flat curve: unchanged
    EXPECT_EQ(SubpixelEnhance(cost, &d), 1);
    EXPECT_NEAR(d.at<float>(0, 0), 3.3f, 1e-5f);
    EXPECT_EQ(d.at<float>(0, 1), -2.0f);
    EXPECT_TRUE(std::isnan(d.at<float>(0, 2)));
    EXPECT_EQ(d.at<float>(0, 3), 4.0f);
  }
}

TEST(SubpixelEnhance, MatchesReferenceOnOddSizes) {
  // uint16 (generic reads) and float32 (the direct-read path) volumes.
  for (const auto& [polarity, type] : {std::pair{Polarity::kCost, CostType::kU16},
                                       std::pair{Polarity::kSimilarity, CostType::kU16},
                                       std::pair{Polarity::kCost, CostType::kF32},
                                       std::pair{Polarity::kSimilarity, CostType::kF32}}) {
    CostVolume cost(131, 97, -3, 15, type, polarity);
    std::mt19937 rng(81);
    for (size_t i = 0; i < cost.num_elements(); ++i) {
      if (type == CostType::kU16) cost.data<uint16_t>()[i] = rng() % 500;
      else cost.data<float>()[i] = static_cast<float>(rng() % 500) * 0.37f;
    }
    const cv::Mat in = testing::RandomDisparity(131, 97, -4.0f, 13.0f, 0.1, true, 82);
    cv::Mat a = in.clone(), b = in.clone();
    SetNumThreads(1);
    const int refined = SubpixelEnhance(cost, &a);
    SetNumThreads(2);
    SubpixelEnhance(cost, &b);
    SetNumThreads(-1);
    EXPECT_TRUE(SameMap(a, ReferenceSubpixel(cost, in)));
    EXPECT_TRUE(SameMap(a, b));
    EXPECT_GT(refined, 3000);
    EXPECT_LT(refined, 131 * 97 * 3 / 4);
    // Values on halves (x.5 rounds away from zero, -0.5 included) and fractions.
    cv::Mat halves = testing::RandomDisparity(131, 97, -4.0f, 13.0f, 0.1, false, 83);
    for (int y = 0; y < halves.rows; ++y) {
      for (int x = 0; x < halves.cols; ++x) {
        float& v = halves.at<float>(y, x);
        if ((x + y) % 3 != 0) v = std::floor(v * 2.0f) / 2.0f;
      }
    }
    cv::Mat c = halves.clone(), e = halves.clone();
    SetNumThreads(1);
    SubpixelEnhance(cost, &c);
    SetNumThreads(2);
    SubpixelEnhance(cost, &e);
    SetNumThreads(-1);
    EXPECT_TRUE(SameMap(c, ReferenceSubpixel(cost, halves)));
    EXPECT_TRUE(SameMap(c, e));
  }
  cv::Mat d(4, 4, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW(SubpixelEnhance(CostVolume(), &d), InvalidArgument);
  EXPECT_THROW(SubpixelEnhance(CostVolume(4, 5, 0, 4, CostType::kF32, Polarity::kCost), &d),
               InvalidArgument);
}

}  // namespace
}  // namespace stereo::refine
