// census / cs_census and the Census-based adcensus (stereo::costs) against naive references (exact
// for the integer costs).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/census/census.h"
#include "stereo/base/error.h"
#include "stereo/costs/costs.h"
#include "stereo/base/parallel.h"
#include "census_reference.h"
#include "test_images.h"

namespace stereo::census {
namespace {

using costs::AdCensusOptions;
using costs::ComputeAdCensusCost;
using testing::NaiveHamming;
using testing::RandomImage;

struct Case {
  int width, height, channels, bits, min_disparity, num_disparities, w, h;
};

const Case kCases[] = {
    {131, 97, 1, 8, -3, 37, 9, 7},  {131, 97, 3, 8, -3, 37, 9, 9},  {131, 97, 1, 16, 0, 64, 5, 5},
    {67, 33, 3, 16, 5, 21, 3, 9},   {331, 11, 1, 8, -20, 300, 9, 9}, {61, 13, 1, 8, 2, 17, 7, 1},
    {9, 9, 1, 8, -4, 9, 9, 9},      {23, 5, 3, 8, -1, 19, 1, 3},
    // 64-disparity blocks of the AVX-512 kernel: whole, one past, and a range starting far left.
    {201, 9, 1, 8, 3, 128, 9, 7},   {77, 8, 1, 8, -70, 129, 9, 7},  {95, 11, 1, 8, 0, 65, 9, 9},
    // D = 256 and 512: the interior pixels' constant-block bodies.
    {301, 7, 1, 8, -2, 256, 9, 7},  {531, 7, 1, 8, 1, 512, 9, 7},
};

void RunStage(const char* name, const OptionList& options, const Image& l, const Image& r,
              int min_d, int num_d, CostVolume* out) {
  StageRegistry registry;
  RegisterCensusStages(&registry);
  costs::RegisterCostStages(&registry);
  auto stage = registry.Create(name, options);
  StereoFrame f;
  f.left = l;
  f.right = r;
  f.min_disparity = min_d;
  f.max_disparity = min_d + num_d;
  f.cost = std::move(*out);
  stage->Run(Context{}, &f);
  *out = std::move(f.cost);
}

void ExpectEqualU8(const CostVolume& v, const std::vector<uint8_t>& want, const std::string& what) {
  ASSERT_EQ(v.type(), CostType::kU8) << what;
  ASSERT_EQ(v.num_elements(), want.size()) << what;
  const uint8_t* got = v.data<uint8_t>();
  size_t bad = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    if (got[i] != want[i] && ++bad < 5) {
      ADD_FAILURE() << what << ": element " << i << " got " << int(got[i]) << " want " << int(want[i]);
    }
  }
  EXPECT_EQ(bad, 0u) << what;
}

TEST(CensusCost, MatchesNaiveReferenceExactly) {
  uint32_t seed = 1;
  CostVolume v;  // reused across cases, as a pipeline does
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    RunStage("census", {{"w", std::to_string(c.w)}, {"h", std::to_string(c.h)}}, l, r,
             c.min_disparity, c.num_disparities, &v);
    EXPECT_EQ(v.min_disparity(), c.min_disparity);
    EXPECT_EQ(v.polarity(), Polarity::kCost);
    ExpectEqualU8(v, NaiveHamming(l, r, c.min_disparity, c.num_disparities, c.w, c.h, false),
                  "census " + std::to_string(c.width) + "x" + std::to_string(c.height) + " window " +
                      std::to_string(c.w) + "x" + std::to_string(c.h));
  }
}

TEST(CsCensusCost, MatchesNaiveReferenceExactly) {
  uint32_t seed = 50;
  CostVolume v;
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    RunStage("cs_census", {{"w", std::to_string(c.w)}, {"h", std::to_string(c.h)}}, l, r,
             c.min_disparity, c.num_disparities, &v);
    ExpectEqualU8(v, NaiveHamming(l, r, c.min_disparity, c.num_disparities, c.w, c.h, true),
                  "cs_census window " + std::to_string(c.w) + "x" + std::to_string(c.h));
  }
}

TEST(CensusTransform, PacksNeighboursRowMajorIntoTwoWordsFor9x9) {
  cv::Mat g(9, 9, CV_32FC1, cv::Scalar(100.0f));
  g.at<float>(0, 0) = 10.0f;  // neighbour 0 of the centre pixel (4, 4): darker -> bit 0
  g.at<float>(8, 8) = 10.0f;  // neighbour 79: bit 79 = word 1, bit 15
  g.at<float>(4, 5) = 200.0f; // neighbour 40 is brighter: stays 0
  CensusDescriptors d;
  CensusTransform(Context{}, g, 9, 9, &d);
  EXPECT_EQ(d.num_bits, 80);
  ASSERT_EQ(d.num_words, 2);
  EXPECT_EQ(d.row(0, 4)[4], 1u);
  EXPECT_EQ(d.row(1, 4)[4], uint64_t{1} << 15);
  CensusTransform(Context{}, g, 9, 7, &d);
  EXPECT_EQ(d.num_bits, 62);
  EXPECT_EQ(d.num_words, 1);
}

// Naive AD-Census straight from Mei et al.'s formula.
std::vector<float> NaiveAdCensus(const Image& l, const Image& r, int min_d, int num_d,
                                 const AdCensusOptions& o) {
  const std::vector<uint8_t> ham = NaiveHamming(l, r, min_d, num_d, o.window_w, o.window_h, false);
  const int width = l.width(), ch = l.channels();
  std::vector<float> out(ham.size());
  for (size_t i = 0; i < ham.size(); ++i) {
    const int k = static_cast<int>(i % num_d);
    const int x = static_cast<int>(i / num_d % width), y = static_cast<int>(i / num_d / width);
    const int xr = x - (min_d + k);
    if (xr < 0 || xr >= width) { out[i] = std::numeric_limits<float>::max(); continue; }
    float sum = 0.0f;
    for (int c = 0; c < ch; ++c) {
      sum += std::fabs(l.pixels.ptr<float>(y)[x * ch + c] - r.pixels.ptr<float>(y)[xr * ch + c]);
    }
    out[i] = (1.0f - std::exp(-(sum / ch) / o.lambda_ad)) + (1.0f - std::exp(-ham[i] / o.lambda_census));
  }
  return out;
}

TEST(AdCensusCost, MatchesNaiveReference) {
  // Tolerance 1e-5 absolute: costs lie in [0, 2), float exp may round differently.
  uint32_t seed = 80;
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    AdCensusOptions o;
    o.window_w = c.w;
    o.window_h = c.h;
    o.lambda_ad = 12.5f;
    CostVolume v;
    ComputeAdCensusCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v);
    ASSERT_EQ(v.type(), CostType::kF32);
    const std::vector<float> want = NaiveAdCensus(l, r, c.min_disparity, c.num_disparities, o);
    ASSERT_EQ(v.num_elements(), want.size());
    size_t bad = 0;
    for (size_t i = 0; i < want.size(); ++i) {
      if (!(std::fabs(v.data<float>()[i] - want[i]) <= 1e-5f) && ++bad < 5) {
        ADD_FAILURE() << "element " << i << " got " << v.data<float>()[i] << " want " << want[i];
      }
    }
    EXPECT_EQ(bad, 0u);
  }
}

// One fractional value in an 8-bit pair sends the volume to the exact (exp) path: at the last
// lane of a full 16-value block and in a row's tail block of the whole-number test. Were it
// missed, the tabulated AD term of the truncated sum would be off by ~0.5 / 3 / lambda_ad.
TEST(AdCensusCost, OneFractionalValueTakesTheExactPath) {
  for (const auto& [x, c] : {std::pair{42, 1}, std::pair{44, 2}}) {  // row values 127 and 134
    const Image l0 = RandomImage(45, 19, 3, 8, 86);
    const Image r = RandomImage(45, 19, 3, 8, 87);
    Image l = l0;
    l.pixels = l0.pixels.clone();
    float& v = l.pixels.ptr<float>(11)[x * 3 + c];
    v += v < 255.0f ? 0.5f : -0.5f;
    AdCensusOptions o;
    o.lambda_ad = 12.5f;
    CostVolume volume;
    ComputeAdCensusCost(Context{}, l, r, -2, 30, o, &volume);
    const std::vector<float> want = NaiveAdCensus(l, r, -2, 30, o);
    size_t bad = 0;
    for (size_t i = 0; i < want.size(); ++i) bad += !(std::fabs(volume.data<float>()[i] - want[i]) <= 1e-5f);
    EXPECT_EQ(bad, 0u) << "fractional value at x " << x << " channel " << c;
  }
}

TEST(AdCensusCost, DefaultsAreMeiEtAl) {
  const AdCensusOptions o;
  EXPECT_EQ(o.lambda_ad, 10.0f);
  EXPECT_EQ(o.lambda_census, 30.0f);
  EXPECT_EQ(o.window_w, 9);
  EXPECT_EQ(o.window_h, 7);
}

TEST(CensusCosts, OneAndTwoThreadsAreBitIdentical) {
  const Image l = RandomImage(131, 97, 3, 8, 300), r = RandomImage(131, 97, 3, 8, 301);
  for (const char* name : {"census", "cs_census", "adcensus"}) {
    CostVolume a, b;
    SetNumThreads(1);
    RunStage(name, {{"w", "9"}, {"h", "9"}}, l, r, -3, 37, &a);
    SetNumThreads(2);
    RunStage(name, {{"w", "9"}, {"h", "9"}}, l, r, -3, 37, &b);
    SetNumThreads(-1);
    ASSERT_EQ(a.size_bytes(), b.size_bytes());
    EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.size_bytes()), 0) << name;
  }
}

TEST(CensusCosts, RejectsBadWindowsAndSmallImages) {
  StageRegistry registry;
  RegisterCensusStages(&registry);
  costs::RegisterCostStages(&registry);  // adcensus
  for (const char* name : {"census", "cs_census", "adcensus"}) {
    for (const OptionList& bad : std::vector<OptionList>{
             {{"w", "8"}}, {{"h", "4"}}, {{"w", "11"}}, {{"h", "0"}}, {{"w", "1"}, {"h", "1"}}, {{"w", "-3"}}}) {
      try {
        registry.Create(name, bad);
        ADD_FAILURE() << name << " accepted " << bad[0].first << "=" << bad[0].second;
      } catch (const OptionError& e) {
        EXPECT_EQ(e.reason(), OptionError::Reason::kInvalid);
        EXPECT_NE(std::string(e.what()).find("odd"), std::string::npos) << e.what();
      }
    }
  }
  EXPECT_THROW(registry.Create("adcensus", {{"lambda_ad", "0"}}), OptionError);
  EXPECT_THROW(registry.Create("adcensus", {{"lambda_census", "-1"}}), OptionError);

  auto stage = registry.Create("census", {{"w", "9"}, {"h", "9"}});
  StereoFrame f;
  f.left = RandomImage(8, 20, 1, 8, 1);
  f.right = RandomImage(8, 20, 1, 8, 2);
  f.max_disparity = 4;
  try {
    stage->Run(Context{}, &f);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("smaller than the 9x9 window"), std::string::npos) << e.what();
  }
  f.left = RandomImage(30, 20, 1, 8, 1);
  f.right = RandomImage(30, 20, 1, 8, 2);
  Context small;
  // The budget covers the uint8 volume (30*20*4) and both 2-word descriptor images (2*30*20*16).
  small.max_memory_bytes = 30 * 20 * 4 + 2 * 30 * 20 * 16 - 1;
  EXPECT_THROW(stage->Run(small, &f), ResourceError);
  small.max_memory_bytes += 1;
  EXPECT_NO_THROW(stage->Run(small, &f));
}

TEST(Registration, RegistersTheCensusFamilyWithItsDefaults) {
  StageRegistry registry;
  RegisterCensusStages(&registry);
  for (const char* name : {"census", "cs_census"}) {
    const StageInfo* info = registry.Find(name);
    ASSERT_NE(info, nullptr) << name;
    EXPECT_EQ(info->kind, StageKind::kCost) << name;
    EXPECT_EQ(registry.Create(name, {})->outputs(), kFieldCost);
  }
  EXPECT_EQ(registry.Find("ad"), nullptr);  // the pixel-wise costs are stereo::costs
  EXPECT_EQ(registry.Modules(), std::vector<std::string>{"census"});
  const StageInfo* census = registry.Find("census");
  ASSERT_EQ(census->options.size(), 2u);
  EXPECT_EQ(census->options[0].key, "w");
  EXPECT_EQ(census->options[0].default_value, "9");
  EXPECT_EQ(census->options[1].default_value, "7");
  EXPECT_THROW(RegisterCensusStages(&registry), InvalidArgument);  // names are taken
}

}  // namespace
}  // namespace stereo::census
