// wta_internal::RowWinnersByParts (the fused kernel's WTA for rows that arrive in parts) against
// the naive first-minimum pick and against WtaRowU16 on the whole row: the same disparities bit
// for bit, for parts of every size in both orders, on odd widths, negative and positive minimum
// disparities, ranges that leave some pixels without a candidate, and rows full of ties.
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/aggregation/wta.h"
#include "stereo/core/cost_volume.h"
#include "wta_reference.h"
#include "wta_row.h"

namespace stereo::aggregation {
namespace {

bool SameBits(float a, float b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  uint32_t ua, ub;
  std::memcpy(&ua, &a, 4);
  std::memcpy(&ub, &b, 4);
  return ua == ub;
}

struct RowCase {
  int width, dmin, nd, max_value;
};

TEST(WtaByParts, EveryPartSizeAndOrderGivesTheWholeRowsDisparities) {
  WtaOptions plain;
  plain.right = true;
  if (!wta_internal::RowWinnersByParts::Applies(plain, 512)) {
    GTEST_SKIP() << "the WTA by parts runs only on the AVX-512 kernels (STEREO_SIMD or the CPU says no)";
  }
  // max_value 9: most curves tie; 3000: few ties. dmin 40 with width 37: no pixel has a candidate.
  const RowCase cases[] = {{1, 0, 3, 3000},    {5, -2, 37, 9},    {37, 40, 16, 3000}, {131, -7, 130, 9},
                           {131, 4, 130, 3000}, {300, 0, 256, 9},  {301, -3, 256, 3000}, {557, -4, 500, 9},
                           {601, 0, 512, 3000}, {263, 2, 250, 40}, {45, -2, 7, 300}};
  std::mt19937 rng(5);
  int compared = 0, valid = 0;
  for (const RowCase& c : cases) {
    CostVolume v(c.width, 1, c.dmin, c.nd, CostType::kU16, Polarity::kCost);
    std::uniform_int_distribution<int> value(0, c.max_value);
    uint16_t* row = v.data<uint16_t>();
    for (size_t i = 0; i < v.num_elements(); ++i) row[i] = static_cast<uint16_t>(value(rng));
    std::vector<float> whole_left(c.width), whole_right(c.width);
    wta_internal::RowScratch scratch;
    wta_internal::WtaRowU16(row, c.width, c.nd, c.nd, c.dmin, plain, whole_left.data(), whole_right.data(), &scratch);
    for (int x = 0; x < c.width; ++x) {
      ASSERT_TRUE(SameBits(whole_left[x], testing::NaivePick(v, 0, x, false, 0, Subpixel::kNone))) << x;
      ASSERT_TRUE(SameBits(whole_right[x], testing::NaivePick(v, 0, x, true, 0, Subpixel::kNone))) << x;
      valid += !std::isnan(whole_left[x]);
    }
    for (int part : {1, 7, 16, 64, c.width}) {
      for (bool ascending : {true, false}) {
        SCOPED_TRACE("width " + std::to_string(c.width) + " [" + std::to_string(c.dmin) + ", " +
                     std::to_string(c.dmin + c.nd) + ") part " + std::to_string(part) +
                     (ascending ? " ascending" : " descending"));
        wta_internal::RowWinnersByParts winners;
        winners.Begin(c.width, c.nd, c.nd, c.dmin, /*right=*/true, ascending);
        // Each part copied alone, so that nothing outside it can be read.
        std::vector<uint16_t> copy;
        for (int j0 = 0; j0 < c.width; j0 += part) {
          const int j1 = std::min(c.width, j0 + part);
          const int x_begin = ascending ? j0 : c.width - j1, x_end = ascending ? j1 : c.width - j0;
          copy.assign(row + static_cast<size_t>(x_begin) * c.nd, row + static_cast<size_t>(x_end) * c.nd);
          winners.Add(copy.data(), x_begin, x_end);
        }
        std::vector<float> left(c.width, 7.f), right(c.width, 7.f);
        winners.Finish(left.data(), right.data());
        int differences = 0;
        for (int x = 0; x < c.width; ++x) {
          differences += !SameBits(left[x], whole_left[x]) + !SameBits(right[x], whole_right[x]);
        }
        EXPECT_EQ(differences, 0);
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 11 * 5 * 2);
  EXPECT_GT(valid, 1000);  // teeth: most pixels have a candidate
}

}  // namespace
}  // namespace stereo::aggregation
