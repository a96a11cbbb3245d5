// Naive winner-takes-all reference shared by the WTA test and the sgm-preset integration test.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "stereo/aggregation/wta.h"
#include "stereo/core/cost_volume.h"

namespace stereo::aggregation::testing {

// Value as a cost (similarity negated), as in wta.h.
inline double CostOf(const CostVolume& v, int y, int x, int k) {
  const double c = v.Get(y, x, k);
  return v.polarity() == Polarity::kCost ? c : -c;
}

// Naive argmin over the valid range with the documented rules; returns NaN if invalid.
inline float NaivePick(const CostVolume& v, int y, int x_of_k_offset, bool right_view, int u,
                       Subpixel sp) {
  const int w = v.width(), nd = v.num_disparities(), dmin = v.min_disparity();
  auto x_at = [&](int k) { return right_view ? x_of_k_offset + dmin + k : x_of_k_offset; };
  auto valid = [&](int k) {
    const int x = x_at(k);
    const int match = right_view ? x_of_k_offset : x - dmin - k;
    return x >= 0 && x < w && match >= 0 && match < w;
  };
  // NaN loses to every number; among numbers the first strict minimum wins.
  auto better = [](double c, double b) { return !std::isnan(c) && (std::isnan(b) || c < b); };
  int best = -1;
  for (int k = 0; k < nd; ++k) {
    if (valid(k) && (best < 0 || better(CostOf(v, y, x_at(k), k), CostOf(v, y, x_at(best), best)))) best = k;
  }
  if (best < 0) return NAN;
  const double b = CostOf(v, y, x_at(best), best);
  if (u > 0) {
    bool any = false;
    double s = 0;
    for (int k = 0; k < nd; ++k) {
      if (!valid(k) || std::abs(k - best) <= 1) continue;
      const double c = CostOf(v, y, x_at(k), k);
      if (!any || c < s) s = c;
      any = true;
    }
    if (any && !(b * (100 + u) < s * 100)) return NAN;
  }
  double off = 0;
  if (sp != Subpixel::kNone && best > 0 && best + 1 < nd && valid(best - 1) && valid(best + 1)) {
    const double cm = CostOf(v, y, x_at(best - 1), best - 1), cp = CostOf(v, y, x_at(best + 1), best + 1);
    if (sp == Subpixel::kParabola) {
      const double den = cm - 2 * b + cp;
      if (den > 0) off = (cm - cp) / (2 * den);
    } else {
      const double den = std::max(cm - b, cp - b);
      if (den > 0) off = (cm - cp) / (2 * den);
    }
  }
  return static_cast<float>(dmin + best + off);
}

}  // namespace stereo::aggregation::testing
