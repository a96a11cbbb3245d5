#include "stereo/aggregation/box.h"

#include <cfloat>
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "test_volumes.h"

namespace stereo::aggregation {
namespace {

using testing::RandomVolume;

// Obvious definition: mean over the clipped window of the computable cells.
double NaiveBox(const CostVolume& in, int r, int y, int x, int k) {
  double sum = 0;
  int count = 0;
  for (int yy = std::max(0, y - r); yy <= std::min(in.height() - 1, y + r); ++yy) {
    for (int xx = std::max(0, x - r); xx <= std::min(in.width() - 1, x + r); ++xx) {
      const double v = in.Get(yy, xx, k);
      if (v == in.WorstValue()) continue;
      sum += v;
      ++count;
    }
  }
  return count > 0 ? sum / count : FLT_MAX;
}

// Max |fast - naive| (relative to max(1, |naive|)) over the volume; worst cells must agree.
double MaxError(const CostVolume& in, int r) {
  CostVolume out;
  AggregateBox(Context{}, in, BoxOptions{r}, &out);
  EXPECT_EQ(out.type(), CostType::kF32);
  EXPECT_EQ(out.min_disparity(), in.min_disparity());
  double err = 0;
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x)
      for (int k = 0; k < in.num_disparities(); ++k) {
        const double ref = NaiveBox(in, r, y, x, k);
        const double got = out.Get(y, x, k);
        if (ref == FLT_MAX) {
          if (got != static_cast<double>(FLT_MAX)) return 1e30;
          continue;
        }
        err = std::max(err, std::fabs(got - static_cast<float>(ref)) / std::max(1.0, std::fabs(ref)));
      }
  return err;
}

TEST(Box, IntegerVolumesMatchNaiveExactly) {
  // Exact: integer sums, and the same double division rounded once to float.
  EXPECT_EQ(MaxError(RandomVolume<uint8_t>(131, 97, -5, 37, 80, 1), 2), 0.0);
  EXPECT_EQ(MaxError(RandomVolume<uint16_t>(61, 43, 3, 13, 60000, 2), 4), 0.0);
  EXPECT_EQ(MaxError(RandomVolume<uint8_t>(17, 11, 0, 5, 255, 3, 0.9), 3), 0.0);  // many empty windows
}

TEST(Box, FloatVolumesMatchNaiveWithinTolerance) {
  // Running sums in double vs direct sums: relative error far below 1e-6.
  EXPECT_LT(MaxError(RandomVolume<float>(131, 97, -5, 37, 2.0, 4), 3), 1e-6);
}

TEST(Box, RadiusZeroIsIdentityAndSimilarityKeepsPolarity) {
  const CostVolume in = RandomVolume<float>(23, 19, 0, 7, 100.0, 5, 0.0, Polarity::kSimilarity);
  CostVolume out;
  AggregateBox(Context{}, in, BoxOptions{0}, &out);
  EXPECT_EQ(out.polarity(), Polarity::kSimilarity);
  for (int k = 0; k < 7; ++k) EXPECT_EQ(out.Get(7, 9, k), in.Get(7, 9, k));
}

TEST(Box, ThreadCountDoesNotChangeResult) {
  const CostVolume in = RandomVolume<float>(131, 97, -5, 37, 2.0, 6);
  CostVolume a, b;
  SetNumThreads(1);
  AggregateBox(Context{}, in, BoxOptions{2}, &a);
  SetNumThreads(2);
  AggregateBox(Context{}, in, BoxOptions{2}, &b);
  SetNumThreads(-1);
  EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.size_bytes()), 0);
}

TEST(Box, RejectsBadRadiusAndEmptyInput) {
  std::string error;
  EXPECT_FALSE(BoxOptions{-1}.IsValid(&error));
  EXPECT_NE(error.find("-1"), std::string::npos);
  EXPECT_FALSE(BoxOptions{51}.IsValid(&error));
  CostVolume out;
  EXPECT_THROW(AggregateBox(Context{}, CostVolume{}, BoxOptions{}, &out), InvalidArgument);
  EXPECT_THROW(AggregateBox(Context{}, RandomVolume<uint8_t>(5, 5, 0, 2, 9, 1), BoxOptions{-2}, &out),
               InvalidArgument);
}

}  // namespace
}  // namespace stereo::aggregation
