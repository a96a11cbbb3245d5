// ad / bt / grad against naive references on odd sizes, ranges and channel counts.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/census/census.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"
#include "test_images.h"

namespace stereo::census {
namespace {

using testing::RandomImage;

// Relative tolerance for float costs: the fast kernels may order float operations differently.
constexpr float kTolerance = 1e-4f;

float Pix(const Image& im, int y, int x, int c) {
  return im.pixels.ptr<float>(y)[x * im.channels() + c];
}

struct Case {
  int width, height, channels, bits, min_disparity, num_disparities;
};

// Odd sizes, negative minimum, 8/16-bit sources, gray/colour, and one range of 300 levels.
const Case kCases[] = {
    {131, 97, 1, 8, -3, 37}, {131, 97, 3, 8, -3, 37}, {131, 97, 1, 16, 0, 64},
    {67, 33, 3, 16, 5, 21},  {331, 9, 1, 8, -20, 300}, {331, 9, 3, 8, 0, 300},
};

void ExpectNear(const CostVolume& got, const std::vector<float>& want, const std::string& what) {
  ASSERT_EQ(got.num_elements(), want.size()) << what;
  const float* g = got.data<float>();
  size_t bad = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    const float tol = kTolerance * std::max(1.0f, std::fabs(want[i]));
    if (!(std::fabs(g[i] - want[i]) <= tol)) {
      if (++bad < 5) ADD_FAILURE() << what << ": element " << i << " got " << g[i] << " want " << want[i];
    }
  }
  EXPECT_EQ(bad, 0u) << what;
}

// Naive AD: obvious loops over pixels, disparities and channels.
std::vector<float> NaiveAd(const Image& l, const Image& r, int min_d, int num_d, float trunc) {
  const int w = l.width(), h = l.height(), ch = l.channels();
  std::vector<float> out;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < num_d; ++k) {
        const int xr = x - (min_d + k);
        if (xr < 0 || xr >= w) { out.push_back(std::numeric_limits<float>::max()); continue; }
        float sum = 0.0f;
        for (int c = 0; c < ch; ++c) sum += std::fabs(Pix(l, y, x, c) - Pix(r, y, xr, c));
        float v = sum / ch;
        if (trunc > 0.0f) v = std::min(v, trunc);
        out.push_back(v);
      }
  return out;
}

TEST(AdCost, MatchesNaiveReference) {
  uint32_t seed = 1;
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    for (float trunc : {0.0f, 20.5f}) {
      AdOptions o;
      o.trunc = trunc;
      CostVolume v;
      ComputeAdCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v);
      EXPECT_EQ(v.type(), CostType::kF32);
      EXPECT_EQ(v.polarity(), Polarity::kCost);
      EXPECT_EQ(v.min_disparity(), c.min_disparity);
      ExpectNear(v, NaiveAd(l, r, c.min_disparity, c.num_disparities, trunc),
                 "ad " + std::to_string(c.width) + "x" + std::to_string(c.height) + "x" +
                     std::to_string(c.channels) + " trunc " + std::to_string(trunc));
    }
  }
}

TEST(AdCost, StageReadsFrameAndRejectsBadInput) {
  StageRegistry registry;
  RegisterCensusStages(&registry);
  auto stage = registry.Create("ad", {{"trunc", "30"}});
  StereoFrame f;
  f.left = RandomImage(40, 20, 1, 8, 7);
  f.right = RandomImage(40, 20, 1, 8, 8);
  f.min_disparity = -2;
  f.max_disparity = 9;
  stage->Run(Context{}, &f);
  EXPECT_EQ(f.cost.num_disparities(), 11);
  EXPECT_EQ(f.cost.min_disparity(), -2);
  EXPECT_FLOAT_EQ(f.cost.at<float>(3, 10, 2),
                  std::min(30.0f, std::fabs(Pix(f.left, 3, 10, 0) - Pix(f.right, 3, 10, 0))));
  EXPECT_EQ(f.cost.at<float>(3, 0, 5), std::numeric_limits<float>::max());  // x - 3 < 0

  EXPECT_THROW(registry.Create("ad", {{"trunc", "-1"}}), OptionError);
  f.right = RandomImage(41, 20, 1, 8, 8);
  EXPECT_THROW(stage->Run(Context{}, &f), InvalidArgument);
  f.right = RandomImage(40, 20, 3, 8, 8);
  EXPECT_THROW(stage->Run(Context{}, &f), InvalidArgument);
  f.right = RandomImage(40, 20, 1, 8, 8);
  Context small;
  small.max_memory_bytes = 1000;
  EXPECT_THROW(stage->Run(small, &f), ResourceError);
}

}  // namespace
}  // namespace stereo::census
