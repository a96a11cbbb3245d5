#include "stereo/aggregation/wta.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "test_volumes.h"
#include "wta_reference.h"

namespace stereo::aggregation {
namespace {

using testing::NaivePick;
using testing::RandomVolume;

void ExpectMatchesNaive(const CostVolume& v, const WtaOptions& o) {
  DisparityMap left, right;
  ComputeWta(Context{}, v, o, &left, o.right ? &right : nullptr);
  int mismatches = 0, valid = 0, invalid = 0;
  for (int y = 0; y < v.height(); ++y) {
    for (int x = 0; x < v.width(); ++x) {
      const float ref = NaivePick(v, y, x, false, o.uniqueness, o.subpixel);
      const float got = left.at(y, x);
      if (std::isnan(ref) != std::isnan(got) || (!std::isnan(ref) && std::fabs(ref - got) > 1e-5f)) ++mismatches;
      std::isnan(ref) ? ++invalid : ++valid;
      if (o.right) {
        const float rref = NaivePick(v, y, x, true, o.uniqueness, o.subpixel);
        const float rgot = right.at(y, x);
        if (std::isnan(rref) != std::isnan(rgot) || (!std::isnan(rref) && std::fabs(rref - rgot) > 1e-5f)) ++mismatches;
      }
    }
  }
  EXPECT_EQ(mismatches, 0) << "type " << CostTypeName(v.type()) << " u=" << o.uniqueness;
  EXPECT_GT(valid, 0);
}

TEST(Wta, MatchesNaiveOnAllTypesBothViewsAndNegativeMinDisparity) {
  const std::vector<CostVolume> volumes = {
      RandomVolume<uint8_t>(131, 97, -5, 37, 80, 1),
      RandomVolume<uint16_t>(131, 41, -5, 37, 2000, 2),  // AVX2 paths
      RandomVolume<uint16_t>(67, 13, 4, 48, 9, 3),       // many ties
      RandomVolume<uint16_t>(45, 7, -2, 7, 300, 6),      // fewer disparities than lanes
      RandomVolume<uint16_t>(161, 5, 3, 130, 5000, 7),   // AVX-512 right view: head, body, tail
      RandomVolume<uint16_t>(197, 5, -3, 128, 40, 8),    // AVX-512 left view: 128 candidates, ties
      RandomVolume<uint16_t>(301, 3, 0, 256, 3000, 9),   // and 256
      RandomVolume<uint16_t>(601, 3, 0, 512, 3000, 11),  // and 512 (16 blocks)
      RandomVolume<uint16_t>(557, 3, -4, 500, 40, 12),   // a partial 16th block, ties
      RandomVolume<uint16_t>(263, 3, 2, 250, 3000, 13),  // a partial 8th block
      RandomVolume<float>(131, 23, -5, 37, 2.0, 4),
      RandomVolume<float>(53, 17, -3, 21, 1.0, 5, 0.05, Polarity::kSimilarity),
      RandomVolume<float>(45, 7, -2, 7, 3.0, 8),     // float: fewer disparities than lanes
      RandomVolume<float>(161, 5, 3, 130, 50.0, 9),  // AVX-512 float: > 128 candidates, head, body, tail
      RandomVolume<float>(149, 3, -7, 128, 1.0, 10, 0.0, Polarity::kSimilarity)};
  for (Subpixel sp : {Subpixel::kNone, Subpixel::kParabola, Subpixel::kEquiangular}) {
    for (int u : {0, 10}) {
      WtaOptions o;
      o.subpixel = sp;
      o.uniqueness = u;
      o.right = true;
      for (const CostVolume& v : volumes) ExpectMatchesNaive(v, o);
    }
  }
}

// uint16 costs with a sub-pixel fit and no uniqueness (the AVX-512 rows fit 16 pixels at a time
// in vectors, the AVX2 rows divide 4 at a time, with a scalar tail): the naive reference's double
// arithmetic bit for bit, not just within 1e-5, in both views, on widths that are not a multiple
// of 16, ranges with negative and positive minima, the fixed-count winner loops (128, 256) and
// ties (fits at the range ends and flat neighbours).
TEST(Wta, Uint16SubpixelIsTheReferenceBitForBit) {
  const std::vector<CostVolume> volumes = {
      RandomVolume<uint16_t>(131, 9, -5, 37, 2000, 21), RandomVolume<uint16_t>(67, 7, 4, 48, 9, 22),
      RandomVolume<uint16_t>(197, 5, -3, 128, 40, 23),  RandomVolume<uint16_t>(301, 3, 0, 256, 3000, 24),
      RandomVolume<uint16_t>(45, 7, -2, 7, 300, 25),    RandomVolume<uint16_t>(161, 5, 3, 130, 5000, 26),
      RandomVolume<uint16_t>(17, 4, 20, 3, 50, 27)};  // no candidate at all for most pixels
  for (Subpixel sp : {Subpixel::kParabola, Subpixel::kEquiangular}) {
    WtaOptions o;
    o.subpixel = sp;
    o.right = true;
    for (const CostVolume& v : volumes) {
      DisparityMap left, right;
      ComputeWta(Context{}, v, o, &left, &right);
      int mismatches = 0, fractional = 0;
      for (int y = 0; y < v.height(); ++y) {
        for (int x = 0; x < v.width(); ++x) {
          for (bool right_view : {false, true}) {
            const float ref = NaivePick(v, y, x, right_view, 0, sp);
            const float got = right_view ? right.at(y, x) : left.at(y, x);
            uint32_t ref_bits, got_bits;
            std::memcpy(&ref_bits, &ref, 4);
            std::memcpy(&got_bits, &got, 4);
            if (std::isnan(ref) ? !std::isnan(got) : ref_bits != got_bits) ++mismatches;
            if (!std::isnan(ref) && ref != std::floor(ref)) ++fractional;
          }
        }
      }
      EXPECT_EQ(mismatches, 0) << v.width() << " x " << v.num_disparities() << " from " << v.min_disparity();
      if (v.width() > 20) {
        EXPECT_GT(fractional, 0) << "the fit never moved a disparity";
      }
    }
  }
}

// Float curves with NaN (also at the first candidate), signed zeros, ties and infinities take the
// same winner as the scalar rule (first strict improvement), in both views and both polarities.
TEST(Wta, FloatSpecialValuesMatchNaive) {
  for (const auto& [polarity, nd] : {std::pair{Polarity::kCost, 40}, std::pair{Polarity::kSimilarity, 40},
                                     std::pair{Polarity::kCost, 150}, std::pair{Polarity::kSimilarity, 128}}) {
    CostVolume v = RandomVolume<float>(61, 9, -2, nd, 4.0, 7, 0.05, polarity);
    float* data = v.data<float>();
    for (size_t i = 0; i < v.num_elements(); ++i) {
      switch (i % 23) {
        case 0: data[i] = NAN; break;
        case 5: data[i] = -0.0f; break;
        case 9: data[i] = 0.0f; break;
        case 13: data[i] = polarity == Polarity::kCost ? -INFINITY : INFINITY; break;
        case 17: data[i] = 1.0f; break;  // many exact ties
        default: break;
      }
    }
    WtaOptions o;
    o.right = true;
    o.subpixel = Subpixel::kNone;  // offsets from NaN neighbours are not the point here
    o.uniqueness = 0;
    SCOPED_TRACE(std::string(polarity == Polarity::kCost ? "cost" : "similarity") + " D " + std::to_string(nd));
    ExpectMatchesNaive(v, o);
  }
}

// One pixel row of width 40 with a hand-made curve at pixel x = 30 (min_disparity 0).
CostVolume Curve(const std::vector<float>& values) {
  CostVolume v(40, 1, 0, static_cast<int>(values.size()), CostType::kF32, Polarity::kCost);
  v.Fill(100.0);
  for (size_t k = 0; k < values.size(); ++k) v.at<float>(0, 30, static_cast<int>(k)) = values[k];
  return v;
}

float Pick(const CostVolume& v, Subpixel sp, int u = 0) {
  WtaOptions o;
  o.subpixel = sp;
  o.uniqueness = u;
  DisparityMap d;
  ComputeWta(Context{}, v, o, &d, nullptr);
  return d.at(0, 30);
}

TEST(Wta, AllNaNCandidatesGiveTheSmallestDisparity) {
  EXPECT_EQ(Pick(Curve({NAN, NAN, NAN}), Subpixel::kNone), 0.0f);
  EXPECT_EQ(Pick(Curve({NAN, NAN, 3.0f, NAN, 1.0f, NAN}), Subpixel::kNone), 4.0f);
  std::vector<float> many(40, NAN);
  many[37] = 5.0f;  // past the vector loop's blocks
  EXPECT_EQ(Pick(Curve(many), Subpixel::kNone), 0.0f) << "x = 30 allows d <= 30 only: all NaN";
  many[12] = 7.0f;
  EXPECT_EQ(Pick(Curve(many), Subpixel::kNone), 12.0f);
}

TEST(Wta, SubpixelFormulasOnHandMadeCurves) {
  const CostVolume v = Curve({9, 9, 4, 1, 2, 9, 9});  // best at d = 3
  EXPECT_FLOAT_EQ(Pick(v, Subpixel::kNone), 3.0f);
  EXPECT_FLOAT_EQ(Pick(v, Subpixel::kParabola), 3.25f);           // (4-2) / (2 (4-2+2))
  EXPECT_FLOAT_EQ(Pick(v, Subpixel::kEquiangular), 3.0f + 1.0f / 3.0f);  // (4-2) / (2 * 3)
  // A symmetric V: no offset. Best at the end of the range: no fit.
  EXPECT_FLOAT_EQ(Pick(Curve({9, 5, 1, 5, 9}), Subpixel::kParabola), 2.0f);
  EXPECT_FLOAT_EQ(Pick(Curve({1, 5, 9}), Subpixel::kParabola), 0.0f);
  // Equiangular on an exact V with slopes 3 around a true minimum at 2.4: c = 3 |d - 2.4|.
  EXPECT_NEAR(Pick(Curve({7.2f, 4.2f, 1.2f, 1.8f, 4.8f}), Subpixel::kEquiangular), 2.4f, 1e-5);
  // Parabola on an exact parabola (d - 1.7)^2 recovers 1.7.
  EXPECT_NEAR(Pick(Curve({2.89f, 0.49f, 0.09f, 1.69f, 5.29f}), Subpixel::kParabola), 1.7f, 1e-5);
}

TEST(Wta, UniquenessFollowsOpenCvRatio) {
  // best 10 at d = 5; its neighbour 10.5 does not count; second best elsewhere 11.
  const CostVolume v = Curve({20, 20, 11, 20, 20, 10, 10.5f, 20, 20});
  EXPECT_FLOAT_EQ(Pick(v, Subpixel::kNone, 5), 5.0f);   // 10 * 105 = 1050 < 1100
  EXPECT_TRUE(std::isnan(Pick(v, Subpixel::kNone, 10)));  // 1100 < 1100 fails
  EXPECT_TRUE(std::isnan(Pick(v, Subpixel::kNone, 15)));
}

TEST(Wta, RightViewAndBordersOnAShiftedPair) {
  // A volume that is 0 exactly at d = 3 everywhere else 50: left = 3 where x >= 3, right = 3
  // where xr + 3 < w. Left pixels x < min_disparity have no candidate at all.
  CostVolume v(20, 2, 2, 4, CostType::kU8, Polarity::kCost);  // d in [2, 6)
  v.Fill(50);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 20; ++x) v.at<uint8_t>(y, x, 1) = 0;
  WtaOptions o;
  o.right = true;
  DisparityMap l, r;
  ComputeWta(Context{}, v, o, &l, &r);
  EXPECT_TRUE(std::isnan(l.at(0, 0)));  // x - d < 0 for every d >= 2
  EXPECT_TRUE(std::isnan(l.at(0, 1)));
  EXPECT_FLOAT_EQ(l.at(0, 2), 2.0f);    // only d = 2 is inside the image
  EXPECT_FLOAT_EQ(l.at(1, 10), 3.0f);
  EXPECT_FLOAT_EQ(r.at(1, 10), 3.0f);
  EXPECT_FLOAT_EQ(r.at(0, 16), 3.0f);
  EXPECT_FLOAT_EQ(r.at(0, 17), 2.0f);  // xr + 3 = 20 is outside: only d = 2 remains
  EXPECT_TRUE(std::isnan(r.at(0, 18)));
}

TEST(Wta, ThreadCountDoesNotChangeResult) {
  const CostVolume v = RandomVolume<uint16_t>(131, 97, -5, 64, 500, 8);
  WtaOptions o;
  o.right = true;
  o.subpixel = Subpixel::kParabola;
  o.uniqueness = 5;
  DisparityMap a, ar, b, br;
  SetNumThreads(1);
  ComputeWta(Context{}, v, o, &a, &ar);
  SetNumThreads(2);
  ComputeWta(Context{}, v, o, &b, &br);
  SetNumThreads(-1);
  EXPECT_EQ(std::memcmp(a.values.data, b.values.data, a.values.total() * 4), 0);
  EXPECT_EQ(std::memcmp(ar.values.data, br.values.data, ar.values.total() * 4), 0);
}

TEST(Wta, RejectsBadOptionsAndEmptyVolume) {
  std::string error;
  WtaOptions o;
  o.uniqueness = 101;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("101"), std::string::npos);
  o.uniqueness = -1;
  EXPECT_FALSE(o.IsValid(&error));
  DisparityMap d;
  EXPECT_THROW(ComputeWta(Context{}, CostVolume{}, WtaOptions{}, &d, nullptr), InvalidArgument);
}

}  // namespace
}  // namespace stereo::aggregation
