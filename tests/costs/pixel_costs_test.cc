// ad / bt / grad against naive references on odd sizes, ranges and channel counts.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/costs/costs.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "../census/test_images.h"

namespace stereo::costs {
namespace {

using census::testing::RandomImage;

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

// One AD-Census volume pinned by the FNV-1a digest of its bytes (8-bit random images).
struct AdCensusDigestCase {
  int width, height, channels, min_disparity, num_disparities, w, h;
  float lambda_ad;
  uint64_t digest;
  int shift = 0;  // intensities divided by 2^shift (floor): low contrast, small AD sums
};

// floor(v / 2^shift) for every intensity: still whole numbers, so the tabulated path runs.
Image LowerContrast(Image image, int shift) {
  image.pixels = image.pixels.clone();
  for (int y = 0; y < image.pixels.rows; ++y) {
    float* row = image.pixels.ptr<float>(y);
    for (int i = 0; i < image.pixels.cols * image.pixels.channels(); ++i) {
      row[i] = std::floor(row[i] / static_cast<float>(1 << shift));
    }
  }
  return image;
}

// Each case's volume against its digest, the images drawn from consecutive seeds; with buffers,
// through the overload that reuses them.
void ExpectAdCensusDigests(const std::vector<AdCensusDigestCase>& cases, uint32_t seed,
                           AdCensusBuffers* buffers) {
  for (const AdCensusDigestCase& c : cases) {
    const Image l = LowerContrast(RandomImage(c.width, c.height, c.channels, 8, seed++), c.shift);
    const Image r = LowerContrast(RandomImage(c.width, c.height, c.channels, 8, seed++), c.shift);
    AdCensusOptions o;
    o.window_w = c.w;
    o.window_h = c.h;
    o.lambda_ad = c.lambda_ad;
    CostVolume v;
    if (buffers) {
      ComputeAdCensusCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v, buffers);
    } else {
      ComputeAdCensusCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v);
    }
    const unsigned char* p = static_cast<const unsigned char*>(v.raw());
    uint64_t hash = 14695981039346656037ull;
    for (size_t i = 0; i < v.size_bytes(); ++i) hash = (hash ^ p[i]) * 1099511628211ull;
    EXPECT_EQ(hash, c.digest) << c.width << "x" << c.height << "x" << c.channels << " D "
                              << c.num_disparities << " window " << c.w << "x" << c.h
                              << " lambda_ad " << c.lambda_ad << " shift " << c.shift;
  }
}

// The AD-Census volume's exact floats as the AVX2 integral-row path made them before its
// AVX-512 form (digests recorded from it): every path (STEREO_SIMD reruns) must reproduce them.
// D covers whole 16-lane blocks and tails, a negative minimum, 1 and 2 descriptor words, 1 and
// 3 channels; the buffers a stage keeps are reused across the cases (sizes differ).
TEST(AdCensusCost, ReproducesTheEarlierFloatsBitForBit) {
  AdCensusBuffers buffers;
  ExpectAdCensusDigests({{61, 29, 3, -3, 70, 9, 7, 300.0f, 2369507546048694245ull},
                         {53, 17, 1, 0, 37, 9, 9, 300.0f, 16890165137792064663ull},
                         {40, 20, 3, 2, 16, 7, 7, 300.0f, 12434521973607260312ull},
                         // 1 channel, 1 word: digest recorded from the AVX2 form (STEREO_SIMD=avx2).
                         {45, 19, 1, -2, 40, 7, 5, 300.0f, 400083381751680590ull}},
                        90, &buffers);
}

// The same at the preset's lambda_ad (10) and smaller, where the AD table ends in a long run of
// 1.0f, and with 9x9 windows (2 descriptor words) at 3 channels; digests recorded from the
// planar AVX-512 form (three channel loads, 64-bit popcounts), every path must reproduce them.
TEST(AdCensusCost, SmallLambdaAdReproducesTheRecordedFloats) {
  ExpectAdCensusDigests({{61, 29, 3, -3, 70, 9, 7, 10.0f, 2605595958558617045ull},
                         {37, 13, 3, 1, 45, 9, 9, 10.0f, 17512865902406558908ull},
                         {61, 29, 3, -3, 70, 9, 7, 10.5f, 14819154808264826516ull},
                         {53, 17, 1, 0, 37, 9, 9, 10.0f, 11216943878289772917ull},
                         {45, 19, 1, -2, 40, 7, 5, 3.0f, 5378483346316953763ull}},
                        120, nullptr);
}

// Low-contrast pairs at 3 channels, where whole groups of AD sums fall below 256 (the AVX-512
// form then looks up only the table's first 256 entries, held in registers) next to groups that
// do not (0..127), or all do (0..31); 1 channel (every sum below 256). Digests recorded from the
// AVX2 and scalar forms (gathers, plain loads).
TEST(AdCensusCost, LowContrastReproducesTheRecordedFloats) {
  ExpectAdCensusDigests({{61, 29, 3, -3, 70, 9, 7, 10.0f, 2134191445604371805ull, 1},
                         {37, 13, 3, 1, 45, 9, 9, 12.5f, 16863741246714189443ull, 3},
                         {53, 17, 1, 0, 37, 9, 7, 10.0f, 16636749322378207621ull, 2}},
                        140, nullptr);
}

TEST(AdCost, StageReadsFrameAndRejectsBadInput) {
  StageRegistry registry;
  RegisterCostStages(&registry);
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

// Naive BT, straight from the definition; Clamp() replaces missing neighbours by the pixel.
float BtRange(const Image& im, int y, int x, int c, bool upper) {
  const int w = im.width();
  const float v = Pix(im, y, x, c);
  const float minus = 0.5f * (v + Pix(im, y, std::max(x - 1, 0), c));
  const float plus = 0.5f * (v + Pix(im, y, std::min(x + 1, w - 1), c));
  return upper ? std::max({v, minus, plus}) : std::min({v, minus, plus});
}

std::vector<float> NaiveBt(const Image& l, const Image& r, int min_d, int num_d, float trunc) {
  const int w = l.width(), h = l.height(), ch = l.channels();
  std::vector<float> out;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < num_d; ++k) {
        const int xr = x - (min_d + k);
        if (xr < 0 || xr >= w) { out.push_back(std::numeric_limits<float>::max()); continue; }
        float sum = 0.0f;
        for (int c = 0; c < ch; ++c) {
          const float lv = Pix(l, y, x, c), rv = Pix(r, y, xr, c);
          const float d_lr = std::max({0.0f, lv - BtRange(r, y, xr, c, true), BtRange(r, y, xr, c, false) - lv});
          const float d_rl = std::max({0.0f, rv - BtRange(l, y, x, c, true), BtRange(l, y, x, c, false) - rv});
          sum += std::min(d_lr, d_rl);
        }
        float v = sum / ch;
        if (trunc > 0.0f) v = std::min(v, trunc);
        out.push_back(v);
      }
  return out;
}

TEST(BtCost, MatchesNaiveReference) {
  uint32_t seed = 100;
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    for (float trunc : {0.0f, 15.0f}) {
      BtOptions o;
      o.trunc = trunc;
      CostVolume v;
      ComputeBtCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v);
      ExpectNear(v, NaiveBt(l, r, c.min_disparity, c.num_disparities, trunc),
                 "bt " + std::to_string(c.width) + "x" + std::to_string(c.channels));
    }
  }
}

// Exact, not near: the AVX2 row (bt_row_avx2.cc, chosen at run time) computes the definition's
// expression lane for lane, so each path (this suite runs again under STEREO_SIMD=avx2 and
// scalar) must give the naive reference's bits, in the vector body and in the tails.
TEST(BtCost, EqualsTheNaiveReferenceBitForBitOnThisSimdPath) {
  uint32_t seed = 700;
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    for (float trunc : {0.0f, 9.5f}) {
      BtOptions o;
      o.trunc = trunc;
      CostVolume v;
      ComputeBtCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v);
      const std::vector<float> want = NaiveBt(l, r, c.min_disparity, c.num_disparities, trunc);
      ASSERT_EQ(v.num_elements(), want.size());
      size_t differ = 0;
      for (size_t i = 0; i < want.size(); ++i) differ += std::memcmp(v.data<float>() + i, &want[i], sizeof(float)) != 0;
      EXPECT_EQ(differ, 0u) << "bt " << c.width << "x" << c.channels << " D=" << c.num_disparities
                            << " trunc " << trunc;
    }
  }
}

TEST(BtCost, IsZeroForHalfPixelShiftOfALinearRamp) {
  // The point of BT: a ramp sampled half a pixel apart still matches with zero cost.
  cv::Mat l(3, 20, CV_32FC1), r(3, 20, CV_32FC1);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 20; ++x) {
      l.at<float>(y, x) = 10.0f * x;
      r.at<float>(y, x) = 10.0f * x + 5.0f;  // right(x) = left(x + 0.5)
    }
  CostVolume v;
  ComputeBtCost(Context{}, Image::FromMat(l, "l"), Image::FromMat(r, "r"), 0, 2, BtOptions{}, &v);
  EXPECT_FLOAT_EQ(v.at<float>(1, 10, 0), 0.0f);  // d = 0: true shift 0.5
  EXPECT_FLOAT_EQ(v.at<float>(1, 10, 1), 0.0f);  // d = 1: true shift 0.5 the other way
  AdOptions ad;
  ComputeAdCost(Context{}, Image::FromMat(l, "l"), Image::FromMat(r, "r"), 0, 2, ad, &v);
  EXPECT_FLOAT_EQ(v.at<float>(1, 10, 0), 5.0f);
}

// Naive gradient cost with its own gradient code.
std::vector<float> NaiveGrad(const Image& l, const Image& r, int min_d, int num_d, const GradOptions& o) {
  const int w = l.width(), h = l.height(), ch = l.channels();
  const cv::Mat lg = l.Gray(), rg = r.Gray();
  auto gx = [&](const cv::Mat& g, int y, int x) {
    return 0.5f * (g.at<float>(y, std::min(x + 1, w - 1)) - g.at<float>(y, std::max(x - 1, 0)));
  };
  auto gy = [&](const cv::Mat& g, int y, int x) {
    return 0.5f * (g.at<float>(std::min(y + 1, h - 1), x) - g.at<float>(std::max(y - 1, 0), x));
  };
  const float big = std::numeric_limits<float>::max();
  std::vector<float> out;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < num_d; ++k) {
        const int xr = x - (min_d + k);
        if (xr < 0 || xr >= w) { out.push_back(big); continue; }
        float g = std::fabs(gx(lg, y, x) - gx(rg, y, xr));
        if (o.vertical) g += std::fabs(gy(lg, y, x) - gy(rg, y, xr));
        if (o.trunc_grad > 0.0f) g = std::min(g, o.trunc_grad);
        float v = (1.0f - o.ad_weight) * g;
        if (o.ad_weight > 0.0f) {
          float sum = 0.0f;
          for (int c = 0; c < ch; ++c) sum += std::fabs(Pix(l, y, x, c) - Pix(r, y, xr, c));
          float ad = sum / ch;
          if (o.trunc_ad > 0.0f) ad = std::min(ad, o.trunc_ad);
          v += o.ad_weight * ad;
        }
        out.push_back(v);
      }
  return out;
}

TEST(GradCost, MatchesNaiveReference) {
  uint32_t seed = 200;
  GradOptions variants[3];
  variants[1].vertical = false;
  variants[1].trunc_grad = 7.0f;
  variants[2].ad_weight = 0.3f;
  variants[2].trunc_ad = 25.0f;
  variants[2].trunc_grad = 9.0f;
  for (const Case& c : kCases) {
    const Image l = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, c.bits, seed++);
    for (const GradOptions& o : variants) {
      CostVolume v;
      ComputeGradCost(Context{}, l, r, c.min_disparity, c.num_disparities, o, &v);
      ExpectNear(v, NaiveGrad(l, r, c.min_disparity, c.num_disparities, o),
                 "grad " + std::to_string(c.width) + "x" + std::to_string(c.channels));
    }
  }
}

TEST(PixelCosts, OneAndTwoThreadsAreBitIdentical) {
  const Image l = RandomImage(131, 97, 3, 8, 300), r = RandomImage(131, 97, 3, 8, 301);
  for (const char* name : {"ad", "bt", "grad"}) {
    StageRegistry registry;
    RegisterCostStages(&registry);
    auto stage = registry.Create(name, {});
    StereoFrame f1, f2;
    f1.left = f2.left = l;
    f1.right = f2.right = r;
    f1.min_disparity = f2.min_disparity = -3;
    f1.max_disparity = f2.max_disparity = 34;
    SetNumThreads(1);
    stage->Run(Context{}, &f1);
    SetNumThreads(2);
    stage->Run(Context{}, &f2);
    SetNumThreads(-1);
    ASSERT_EQ(f1.cost.size_bytes(), f2.cost.size_bytes());
    EXPECT_EQ(std::memcmp(f1.cost.raw(), f2.cost.raw(), f1.cost.size_bytes()), 0) << name;
  }
}

TEST(PixelCosts, IsValidRejectsBadOptions) {
  std::string error;
  GradOptions g;
  g.ad_weight = 1.5f;
  EXPECT_FALSE(g.IsValid(&error));
  EXPECT_NE(error.find("ad_weight"), std::string::npos);
  g.ad_weight = 0.5f;
  g.trunc_grad = -2.0f;
  EXPECT_FALSE(g.IsValid(&error));
  EXPECT_NE(error.find("trunc_grad"), std::string::npos);
  BtOptions b;
  b.trunc = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(b.IsValid(&error));
  AdOptions a;
  a.trunc = -0.5f;
  EXPECT_FALSE(a.IsValid(&error));
  EXPECT_NE(error.find("-0.5"), std::string::npos);
  EXPECT_TRUE(AdOptions{}.IsValid(&error));
  EXPECT_TRUE(GradOptions{}.IsValid(&error));
}

TEST(Registration, RegistersEveryCostStageWithItsKind) {
  StageRegistry registry;
  RegisterCostStages(&registry);
  for (const char* name : {"ad", "bt", "grad", "adcensus"}) {
    const StageInfo* info = registry.Find(name);
    ASSERT_NE(info, nullptr) << name;
    EXPECT_EQ(info->kind, StageKind::kCost) << name;
    auto stage = registry.Create(name, {});
    EXPECT_EQ(stage->name(), name);
    EXPECT_EQ(stage->outputs(), kFieldCost);
  }
  EXPECT_EQ(registry.Find("census"), nullptr);  // stereo::census registers its own
  EXPECT_EQ(registry.Modules(), std::vector<std::string>{"costs"});
  EXPECT_THROW(RegisterCostStages(&registry), InvalidArgument);  // names are taken
}

}  // namespace
}  // namespace stereo::costs
