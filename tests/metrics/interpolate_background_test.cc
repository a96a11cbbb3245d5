#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "metrics_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

using testing::kNaN;
using testing::MapOf;

void ExpectMap(const DisparityMap& actual, const DisparityMap& expected) {
  ASSERT_EQ(actual.values.size(), expected.values.size());
  for (int y = 0; y < expected.height(); ++y)
    for (int x = 0; x < expected.width(); ++x) EXPECT_EQ(actual.at(y, x), expected.at(y, x)) << x << "," << y;
}

TEST(InterpolateBackground, RowRunsTakeTheFartherNeighbourAndBordersExtend) {
  // [NaN 5 NaN NaN 3 NaN]: left border run -> 5; interior run between 5 and 3 -> 3; right -> 3.
  ExpectMap(InterpolateBackground(MapOf({{kNaN, 5, kNaN, kNaN, 3, kNaN}})), MapOf({{5, 5, 3, 3, 3, 3}}));
  // A single valid value fills the whole row; valid pixels never change.
  ExpectMap(InterpolateBackground(MapOf({{kNaN, kNaN, 7}})), MapOf({{7, 7, 7}}));
  ExpectMap(InterpolateBackground(MapOf({{1.5f, 9, 2}})), MapOf({{1.5f, 9, 2}}));
}

TEST(InterpolateBackground, EmptyRowsUseTheColumnPassOrBecomeMinusOne) {
  //   NaN NaN NaN NaN        5  5  3  3   <- above the first valid row: copied from row 1
  //   NaN  5  NaN  3    ->   5  5  3  3
  //   NaN NaN NaN NaN       -1 -1 -1 -1   <- between valid rows: the devkit leaves it invalid
  //    2  NaN  8  NaN        2  2  8  8
  //   NaN NaN NaN NaN        2  2  8  8   <- below the last valid row: copied from row 3
  const DisparityMap in = MapOf({{kNaN, kNaN, kNaN, kNaN},
                                 {kNaN, 5, kNaN, 3},
                                 {kNaN, kNaN, kNaN, kNaN},
                                 {2, kNaN, 8, kNaN},
                                 {kNaN, kNaN, kNaN, kNaN}});
  const DisparityMap expected =
      MapOf({{5, 5, 3, 3}, {5, 5, 3, 3}, {-1, -1, -1, -1}, {2, 2, 8, 8}, {2, 2, 8, 8}});
  ExpectMap(InterpolateBackground(in), expected);
  ExpectMap(InterpolateBackground(MapOf({{kNaN, kNaN}, {kNaN, kNaN}})), MapOf({{-1, -1}, {-1, -1}}));
  EXPECT_THROW(InterpolateBackground(DisparityMap()), InvalidArgument);
}

// Reference written the other way round: per pixel, search the original row for the nearest valid
// neighbours; then whole rows (after the row pass a row is either complete or empty).
DisparityMap NaiveInterpolate(const DisparityMap& in) {
  DisparityMap rows = in;
  rows.values = in.values.clone();
  std::vector<bool> row_has_value(in.height(), false);
  for (int y = 0; y < in.height(); ++y) {
    for (int x = 0; x < in.width(); ++x) {
      if (DisparityMap::IsValid(in.at(y, x))) { row_has_value[y] = true; continue; }
      int left = x - 1, right = x + 1;
      while (left >= 0 && !DisparityMap::IsValid(in.at(y, left))) --left;
      while (right < in.width() && !DisparityMap::IsValid(in.at(y, right))) ++right;
      const bool has_left = left >= 0, has_right = right < in.width();
      if (has_left && has_right) rows.at(y, x) = std::min(in.at(y, left), in.at(y, right));
      else if (has_left) rows.at(y, x) = in.at(y, left);
      else if (has_right) rows.at(y, x) = in.at(y, right);
    }
  }
  int first = -1, last = -1;
  for (int y = 0; y < in.height(); ++y) {
    if (row_has_value[y]) { if (first < 0) first = y; last = y; }
  }
  DisparityMap out = rows;
  out.values = rows.values.clone();
  for (int y = 0; y < in.height(); ++y) {
    for (int x = 0; x < in.width(); ++x) {
      if (row_has_value[y]) continue;
      if (first >= 0 && y < first) out.at(y, x) = rows.at(first, x);
      else if (last >= 0 && y > last) out.at(y, x) = rows.at(last, x);
      else out.at(y, x) = -1.0f;
    }
  }
  return out;
}

TEST(InterpolateBackground, MatchesNaiveReferenceOnRandomOddMaps) {
  std::mt19937 rng(42);
  for (double p_invalid : {0.1, 0.6, 0.97}) {
    DisparityMap map(131, 97);
    std::uniform_real_distribution<float> value(0.0f, 100.0f), coin(0.0f, 1.0f);
    for (int y = 0; y < map.height(); ++y) {
      const bool empty_row = coin(rng) < 0.05f;
      for (int x = 0; x < map.width(); ++x)
        map.at(y, x) = (empty_row || coin(rng) < p_invalid) ? kNaN : value(rng);
    }
    ExpectMap(InterpolateBackground(map), NaiveInterpolate(map));
  }
}

}  // namespace
}  // namespace stereo::metrics
