#include "stereo/aggregation/sgm.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "sgm_internal.h"  // AggregateSgmWith: test every sweep implementation
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"
#include "sgm_reference.h"

namespace stereo::aggregation {
namespace {

using testing::NaiveSgm;

Image GrayImage(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> v(0, 40);
  cv::Mat m(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<float>(y, x) = static_cast<float>(((x / 11) * 37 % 200) + v(rng));
  Image image;
  image.pixels = m;
  return image;
}

template <typename T>
CostVolume RandomVolume(int w, int h, int dmin, int nd, int max_value, unsigned seed,
                        double worst_fraction = 0.05) {
  CostVolume v(w, h, dmin, nd, CostTypeOf<T>::value, Polarity::kCost);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> dist(0, max_value);
  std::bernoulli_distribution worst(worst_fraction);
  T* p = v.data<T>();
  for (size_t i = 0; i < v.num_elements(); ++i) {
    p[i] = worst(rng) ? static_cast<T>(v.WorstValue()) : static_cast<T>(dist(rng));
  }
  return v;
}

void ExpectEqualsNaiveOnce(const CostVolume& in, const Image& left, const SgmOptions& o,
                           sgm_internal::SweepChoice choice, CostType expected_type,
                           const std::vector<int64_t>& ref) {
  CostVolume out;
  // With a progress callback (which must not change the result): the rows of both sweeps,
  // never decreasing, ending at 1.
  std::vector<double> seen;
  Context context;
  context.progress = [&](double f) { seen.push_back(f); };
  sgm_internal::AggregateSgmWith(context, in, left, o, choice, &out);
  ASSERT_FALSE(seen.empty());
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_EQ(seen.back(), 1.0);
  EXPECT_GE(seen.size(), std::min<size_t>(10, in.height()));
  ASSERT_EQ(out.type(), expected_type);
  ASSERT_EQ(out.min_disparity(), in.min_disparity());
  size_t mismatches = 0;
  double max_ref = 0;
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x)
      for (int k = 0; k < in.num_disparities(); ++k) {
        const double r = static_cast<double>(ref[(static_cast<size_t>(y) * in.width() + x) * in.num_disparities() + k]);
        max_ref = std::max(max_ref, r);
        mismatches += out.Get(y, x, k) != r;
      }
  EXPECT_EQ(mismatches, 0u) << "paths=" << o.num_paths << " adaptive=" << o.adaptive_p2;
  EXPECT_GT(max_ref, 0.0);
}

// Every sweep implementation that applies (8-bit and 16-bit AVX2 paths, scalar) must equal the
// reference.
void ExpectEqualsNaive(const CostVolume& in, const Image& left, const SgmOptions& o,
                       CostType expected_type) {
  using sgm_internal::SweepChoice;
  const std::vector<int64_t> ref = NaiveSgm(in, left.pixels, o);
  for (SweepChoice choice : {SweepChoice::kAuto, SweepChoice::kNoPath8, SweepChoice::kScalar}) {
    SCOPED_TRACE(choice == SweepChoice::kAuto ? "default sweeps"
                 : choice == SweepChoice::kNoPath8 ? "no 8-bit paths" : "scalar sweeps");
    ExpectEqualsNaiveOnce(in, left, o, choice, expected_type, ref);
  }
}

TEST(Sgm, MatchesTextbookRecursionOnOddSizesU8) {
  const CostVolume in = RandomVolume<uint8_t>(131, 97, -5, 37, 80, 1);
  const Image left = GrayImage(131, 97, 2);
  for (int paths : {4, 8, 16}) {
    for (bool adaptive : {false, true}) {
      SgmOptions o;
      o.num_paths = paths;
      o.p1 = 7;
      o.p2 = 90;
      o.adaptive_p2 = adaptive;
      ExpectEqualsNaive(in, left, o, CostType::kU16);
    }
  }
}

// Census-like volumes (uint8, small Cmax) take the 8-bit paths: whole 32-disparity chunks read
// straight from the volume, other counts staged; a declared bound replaces the scanned maximum.
TEST(Sgm, EightBitPathsMatchTheReference) {
  const Image left = GrayImage(67, 29, 21);
  // 128, 256 and 512: the 64-lane sweep's bodies with a constant chunk count (sgm_sweep8_avx512.h).
  for (int nd : {64, 96, 33, 128, 256, 512}) {
    for (int paths : {4, 8, 16}) {
      SCOPED_TRACE("nd=" + std::to_string(nd) + " paths=" + std::to_string(paths));
      CostVolume in = RandomVolume<uint8_t>(67, 29, nd == 33 ? -4 : 0, nd, 62, 30 + nd, 0.1);
      in.set_cost_bound(62);
      SgmOptions o;
      o.num_paths = paths;
      o.p1 = 8;
      o.p2 = 193;  // the largest P2 with 8-bit paths: 62 + 193 = 255
      o.adaptive_p2 = paths == 8;
      ExpectEqualsNaive(in, left, o, CostType::kU16);
      using sgm_internal::SweepChoice;
      CostVolume out;
      // STEREO_SIMD=scalar (or a CPU without AVX2) leaves only the scalar sweeps.
      const bool simd = static_cast<int>(ActiveSimd()) >= static_cast<int>(SimdLevel::kAvx2);
      EXPECT_STREQ(sgm_internal::AggregateSgmWith(Context{}, in, left, o, SweepChoice::kAuto, &out),
                   simd ? "path8" : "scalar");
      o.p2 = 194;  // one more and 8 bits could overflow: 16-bit paths
      EXPECT_STREQ(sgm_internal::AggregateSgmWith(Context{}, in, left, o, SweepChoice::kAuto, &out),
                   simd ? "path16" : "scalar");
    }
  }
}

// Worst cells (255) cost Cmax, the declared bound when there is one, else the scanned maximum.
TEST(Sgm, WorstCellsCostTheDeclaredBoundOrTheLargestComputableCost) {
  CostVolume in(5, 1, 0, 2, CostType::kU8, Polarity::kCost);
  const uint8_t values[] = {10, 255, 3, 4, 255, 255, 7, 1, 2, 40};
  std::memcpy(in.data<uint8_t>(), values, sizeof(values));
  SgmOptions o;
  o.num_paths = 4;
  o.p1 = 1;
  o.p2 = 2;
  CostVolume out;
  const Image left = GrayImage(5, 1, 1);
  ExpectEqualsNaive(in, left, o, CostType::kU16);
  AggregateSgm(Context{}, in, left, o, &out);
  const double scanned = out.Get(0, 0, 1);  // pixel 0, d = 1 holds 255 -> Cmax = 40
  in.set_cost_bound(50);
  ExpectEqualsNaive(in, left, o, CostType::kU16);
  AggregateSgm(Context{}, in, left, o, &out);
  EXPECT_EQ(out.Get(0, 0, 1) - scanned, 4 * (50 - 40)) << "each of the 4 paths sees C = 50";
}

TEST(Sgm, WideSumsGoToFloatOutputAndLargeCostsToWidePaths) {
  const Image left = GrayImage(45, 23, 3);
  SgmOptions o;
  o.p1 = 300;
  o.p2 = 9000;
  // Path costs fit uint16 (3000 + 9000), the 8-path sum does not: float output.
  ExpectEqualsNaive(RandomVolume<uint16_t>(45, 23, 3, 256, 3000, 4), left, o, CostType::kF32);
  // D = 256 with costs up to 60000: uint32 path costs.
  o.p2 = 20000;
  o.num_paths = 16;
  o.adaptive_p2 = true;
  ExpectEqualsNaive(RandomVolume<uint16_t>(45, 23, -7, 256, 60000, 5), left, o, CostType::kF32);
  // uint8 with the largest P2 that still gives uint16 output for 8 paths: 8 * (255 + 7936) = 65528.
  o = {};
  o.p1 = 10;
  o.p2 = 7936;
  ExpectEqualsNaive(RandomVolume<uint8_t>(45, 23, 0, 256, 255, 6, 0.3), left, o, CostType::kU16);
}

TEST(Sgm, FloatVolumesAreScaledToIntegers) {
  CostVolume in(53, 31, -3, 21, CostType::kF32, Polarity::kCost);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.0f, 2.0f);
  for (size_t i = 0; i < in.num_elements(); ++i) in.data<float>()[i] = (i % 17 == 0) ? FLT_MAX : u(rng);
  SgmOptions o;
  o.p1 = 0.2f;
  o.p2 = 1.5f;
  o.float_scale = 64.0f;
  ExpectEqualsNaive(in, GrayImage(53, 31, 1), o, CostType::kU16);
}

TEST(Sgm, OneAndTwoThreadsAreBitIdentical) {
  const CostVolume in = RandomVolume<uint8_t>(131, 97, -5, 37, 80, 11);
  const Image left = GrayImage(131, 97, 12);
  SgmOptions o;
  o.adaptive_p2 = true;
  CostVolume a, b;
  SetNumThreads(1);
  AggregateSgm(Context{}, in, left, o, &a);
  SetNumThreads(2);
  AggregateSgm(Context{}, in, left, o, &b);
  SetNumThreads(-1);
  ASSERT_EQ(a.size_bytes(), b.size_bytes());
  EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.size_bytes()), 0);
}

TEST(Sgm, RejectsInvalidOptionsAndInputs) {
  std::string error;
  SgmOptions o;
  o.num_paths = 6;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("4, 8 or 16"), std::string::npos);
  o = {};
  o.p1 = 20;
  o.p2 = 10;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("p2 must be >= p1"), std::string::npos);
  o = {};
  o.float_scale = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.p1 = -1;
  EXPECT_FALSE(o.IsValid(&error));

  CostVolume sim(8, 4, 0, 4, CostType::kF32, Polarity::kSimilarity);
  CostVolume out;
  EXPECT_THROW(AggregateSgm(Context{}, sim, Image{}, SgmOptions{}, &out), InvalidArgument);
  CostVolume in(8, 4, 0, 4, CostType::kU8, Polarity::kCost);
  in.Fill(1);
  SgmOptions adaptive;
  adaptive.adaptive_p2 = true;
  EXPECT_THROW(AggregateSgm(Context{}, in, Image{}, adaptive, &out), InvalidArgument);
  SgmOptions huge;
  huge.p2 = 40000;
  EXPECT_THROW(AggregateSgm(Context{}, in, Image{}, huge, &out), InvalidArgument);
  Context tight;
  tight.max_memory_bytes = 100;
  EXPECT_THROW(AggregateSgm(tight, in, Image{}, SgmOptions{}, &out), ResourceError);
}

}  // namespace
}  // namespace stereo::aggregation
