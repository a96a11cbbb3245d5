#include "stereo/datasets/synthetic.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "stereo/base/error.h"

namespace stereo::datasets {
namespace {

// Channel c of pixel (x, y).
float Pixel(const Image& image, int y, int x, int c) {
  return image.pixels.ptr<float>(y)[x * image.channels() + c];
}

// Number of non-occluded left pixels whose right match (x - d, integer d) differs in any channel.
int WarpMismatches(const SyntheticPair& p, int* checked) {
  int bad = 0;
  *checked = 0;
  for (int y = 0; y < p.left.height(); ++y) {
    for (int x = 0; x < p.left.width(); ++x) {
      if (p.nonoccluded.at<uint8_t>(y, x) != 255) continue;
      const int xr = x - static_cast<int>(p.ground_truth.at(y, x));
      ++*checked;
      for (int c = 0; c < p.left.channels(); ++c) {
        if (Pixel(p.left, y, x, c) != Pixel(p.right, y, xr, c)) {
          ++bad;
          break;
        }
      }
    }
  }
  return bad;
}

TEST(Synthetic, RightWarpedByGtEqualsLeftAtNonOccludedPixels) {
  SyntheticOptions o;  // 131x97, gray, 8 bit, integer disparities, 3 objects
  const SyntheticPair p = MakeSyntheticPair(o);
  ASSERT_EQ(p.left.width(), 131);
  ASSERT_EQ(p.left.height(), 97);
  EXPECT_EQ(p.left.channels(), 1);
  int checked = 0;
  EXPECT_EQ(WarpMismatches(p, &checked), 0);
  // Most pixels are visible, but the objects do occlude some background.
  EXPECT_GT(checked, 131 * 97 * 8 / 10);
  EXPECT_LT(checked, 131 * 97);
}

TEST(Synthetic, ColourSixteenBitWarpIsExactToo) {
  SyntheticOptions o;
  o.width = 77;
  o.height = 45;
  o.channels = 3;
  o.bit_depth = 16;
  o.num_objects = 5;
  o.max_disparity = 25.0f;
  o.seed = 99;
  const SyntheticPair p = MakeSyntheticPair(o);
  EXPECT_EQ(p.left.channels(), 3);
  EXPECT_EQ(p.left.source_bit_depth, 16);
  int checked = 0;
  EXPECT_EQ(WarpMismatches(p, &checked), 0);
  EXPECT_GT(checked, 0);
  // The channels really differ (independent textures), so colour carries information.
  int differing = 0;
  for (int x = 0; x < o.width; ++x) differing += Pixel(p.left, 10, x, 0) != Pixel(p.left, 10, x, 2);
  EXPECT_GT(differing, o.width / 2);
}

TEST(Synthetic, MaskIsExactlyTheLeftRightConsistencyOfTheTwoGts) {
  // In integer mode a left pixel is visible iff its match is inside the right image and the
  // right GT there points back with the same disparity.
  for (uint64_t seed : {1u, 2u, 3u, 4u}) {
    SyntheticOptions o;
    o.seed = seed;
    o.num_objects = 6;
    o.background_disparity = 7.0f;
    const SyntheticPair p = MakeSyntheticPair(o);
    int occluded = 0;
    for (int y = 0; y < o.height; ++y) {
      for (int x = 0; x < o.width; ++x) {
        const float d = p.ground_truth.at(y, x);
        ASSERT_EQ(d, std::round(d));
        const int xr = x - static_cast<int>(d);
        const bool consistent = xr >= 0 && p.ground_truth_right.at(y, xr) == d;
        ASSERT_EQ(p.nonoccluded.at<uint8_t>(y, x), consistent ? 255 : 0) << "seed " << seed << " at " << x << "," << y;
        occluded += consistent ? 0 : 1;
      }
    }
    // The left border (x < background disparity) alone is occluded: 7 columns.
    EXPECT_GE(occluded, 7 * o.height);
  }
}

TEST(Synthetic, GroundTruthRangesAndMaxDisparity) {
  SyntheticOptions o;
  o.num_objects = 8;
  o.max_disparity = 17.0f;
  const SyntheticPair p = MakeSyntheticPair(o);
  EXPECT_DOUBLE_EQ(p.ground_truth.Density(), 1.0);
  EXPECT_DOUBLE_EQ(p.ground_truth_right.Density(), 1.0);
  double lo = 0, hi = 0;
  cv::minMaxLoc(p.ground_truth.values, &lo, &hi);
  EXPECT_EQ(lo, 4.0);  // background
  EXPECT_GT(hi, 4.0);
  EXPECT_LE(hi, 17.0);
  double lo_r = 0, hi_r = 0;
  cv::minMaxLoc(p.ground_truth_right.values, &lo_r, &hi_r);
  EXPECT_EQ(p.max_disparity, static_cast<int>(std::ceil(std::max(hi, hi_r))) + 1);
}

TEST(Synthetic, SameSeedIdenticalDifferentSeedDifferent) {
  SyntheticOptions o;
  o.channels = 3;
  o.noise_sigma = 2.0f;
  const SyntheticPair a = MakeSyntheticPair(o);
  const SyntheticPair b = MakeSyntheticPair(o);
  EXPECT_EQ(cv::norm(a.left.pixels, b.left.pixels, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.right.pixels, b.right.pixels, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.ground_truth.values, b.ground_truth.values, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.nonoccluded, b.nonoccluded, cv::NORM_INF), 0.0);
  o.seed = 2;
  const SyntheticPair c = MakeSyntheticPair(o);
  EXPECT_GT(cv::norm(a.left.pixels, c.left.pixels, cv::NORM_L1), 1000.0);
  EXPECT_GT(cv::norm(a.ground_truth.values, c.ground_truth.values, cv::NORM_L1), 10.0);
}

TEST(Synthetic, FixedSeedGivesGoldenValues) {
  // Golden values of this implementation: the generator must not drift silently (tests of other
  // modules rely on its scenes). Pure integer/IEEE arithmetic, so they hold on every platform.
  const SyntheticPair p = MakeSyntheticPair(SyntheticOptions{});
  EXPECT_EQ(cv::sum(p.left.pixels)[0], 1625125.0);
  EXPECT_EQ(cv::sum(p.right.pixels)[0], 1627337.0);
  EXPECT_EQ(cv::sum(p.ground_truth.values)[0], 61734.0);
  EXPECT_EQ(cv::countNonZero(p.nonoccluded), 12065);
  EXPECT_EQ(p.left.pixels.at<float>(0, 0), 154.0f);
  EXPECT_EQ(p.left.pixels.at<float>(50, 70), 130.0f);
  // Texture levels stay inside the documented 8-bit band [30, 225], with real contrast.
  double lo = 0, hi = 0;
  cv::minMaxLoc(p.left.pixels, &lo, &hi);
  EXPECT_GE(lo, 30.0);
  EXPECT_LE(hi, 225.0);
  EXPECT_GT(hi - lo, 150.0);
}

TEST(Synthetic, NoiseHasTheRequestedSigma) {
  SyntheticOptions o;
  o.width = 201;
  o.height = 151;
  o.noise_sigma = 3.0f;
  const SyntheticPair p = MakeSyntheticPair(o);
  // Left minus warped right = difference of two independent noises: sigma * sqrt(2).
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int y = 0; y < o.height; ++y) {
    for (int x = 0; x < o.width; ++x) {
      if (p.nonoccluded.at<uint8_t>(y, x) != 255) continue;
      const int xr = x - static_cast<int>(p.ground_truth.at(y, x));
      const double diff = Pixel(p.left, y, x, 0) - Pixel(p.right, y, xr, 0);
      sum += diff;
      sum2 += diff * diff;
      ++n;
    }
  }
  const double mean = sum / n, sigma = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.1);
  EXPECT_NEAR(sigma, 3.0 * std::sqrt(2.0), 0.3);  // rounding to integers adds ~0.4^2
}

// Naive 5x5 SAD winner-take-all: the texture must be matchable by the simplest local method.
TEST(Synthetic, TextureIsMatchableBySad) {
  SyntheticOptions o;
  o.num_objects = 4;
  const SyntheticPair p = MakeSyntheticPair(o);
  const int r = 2;
  int good = 0, total = 0;
  for (int y = r; y < o.height - r; ++y) {
    for (int x = r + p.max_disparity; x < o.width - r; ++x) {
      if (p.nonoccluded.at<uint8_t>(y, x) != 255) continue;
      int best_d = 0;
      double best = 1e30;
      for (int d = 0; d < p.max_disparity; ++d) {
        double sad = 0;
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx)
            sad += std::fabs(Pixel(p.left, y + dy, x + dx, 0) - Pixel(p.right, y + dy, x + dx - d, 0));
        if (sad < best) { best = sad; best_d = d; }
      }
      good += std::fabs(best_d - p.ground_truth.at(y, x)) <= 1.0f;
      ++total;
    }
  }
  ASSERT_GT(total, 1000);
  EXPECT_GT(static_cast<double>(good) / total, 0.9);
}

TEST(Synthetic, SlantedRealValuedSceneIsConsistent) {
  SyntheticOptions o;
  o.integer_disparities = false;
  o.background_disparity = 8.0f;
  o.background_slant = 0.05f;
  o.max_disparity = 24.0f;
  o.num_objects = 4;
  o.seed = 7;
  const SyntheticPair p = MakeSyntheticPair(o);
  // Background columns follow the slant exactly (up to float rounding).
  int fractional = 0;
  for (int x = 0; x < o.width; ++x) {
    const float d = p.ground_truth.at(0, x);
    fractional += d != std::round(d);
  }
  EXPECT_GT(fractional, o.width / 2);
  // Right GT at the (rounded) match of a visible pixel agrees up to the surface slope.
  int checked = 0;
  double photometric = 0, photometric_shifted = 0;
  for (int y = 0; y < o.height; ++y) {
    for (int x = 4; x < o.width; ++x) {
      if (p.nonoccluded.at<uint8_t>(y, x) != 255) continue;
      const float d = p.ground_truth.at(y, x);
      const double xr = x - d;
      const int x0 = static_cast<int>(std::floor(xr));
      if (x0 < 1 || x0 + 1 >= o.width - 3) continue;
      // The match lies between two right pixels; at an occlusion edge only one of them sees the
      // same surface. Within a surface the right GT changes by b / (1 - b) < 0.09 per pixel.
      const float gap = std::min(std::fabs(p.ground_truth_right.at(y, x0) - d),
                                 std::fabs(p.ground_truth_right.at(y, x0 + 1) - d));
      EXPECT_LT(gap, 0.1f) << x << "," << y;
      const double t = xr - x0;
      const double warped = (1 - t) * Pixel(p.right, y, x0, 0) + t * Pixel(p.right, y, x0 + 1, 0);
      photometric += std::fabs(warped - Pixel(p.left, y, x, 0));
      photometric_shifted += std::fabs(Pixel(p.right, y, x0 + 3, 0) - Pixel(p.left, y, x, 0));
      ++checked;
    }
  }
  ASSERT_GT(checked, 1000);
  // Sub-pixel warping is not exact (piecewise-linear texture) but far better than a 3 px miss.
  EXPECT_LT(photometric / checked, 0.35 * photometric_shifted / checked);
}

TEST(Synthetic, InvalidOptionsAreRejectedWithTheField) {
  auto expect_invalid = [](SyntheticOptions o, const std::string& field) {
    std::string error;
    EXPECT_FALSE(o.IsValid(&error)) << field;
    EXPECT_NE(error.find(field), std::string::npos) << error;
    EXPECT_THROW(MakeSyntheticPair(o), InvalidArgument);
  };
  SyntheticOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  { auto b = o; b.width = 15; expect_invalid(b, "width"); }
  { auto b = o; b.height = 0; expect_invalid(b, "height"); }
  { auto b = o; b.channels = 4; expect_invalid(b, "channels"); }
  { auto b = o; b.bit_depth = 12; expect_invalid(b, "bit_depth"); }
  { auto b = o; b.background_disparity = -1.0f; expect_invalid(b, "background_disparity"); }
  { auto b = o; b.background_disparity = NAN; expect_invalid(b, "background_disparity"); }
  { auto b = o; b.num_objects = 17; expect_invalid(b, "num_objects"); }
  { auto b = o; b.max_disparity = 130.0f; expect_invalid(b, "max_disparity"); }
  { auto b = o; b.max_disparity = 4.5f; expect_invalid(b, "max_disparity"); }  // no room in front
  { auto b = o; b.noise_sigma = -1.0f; expect_invalid(b, "noise_sigma"); }
  { auto b = o; b.background_slant = 0.6f; expect_invalid(b, "background_slant"); }
  { auto b = o; b.integer_disparities = false; b.background_slant = 0.1f; expect_invalid(b, "background_slant"); }
  // No objects: any max >= background is fine.
  { auto b = o; b.num_objects = 0; b.max_disparity = 4.0f; EXPECT_TRUE(b.IsValid(&error)) << error; }
}

}  // namespace
}  // namespace stereo::datasets
