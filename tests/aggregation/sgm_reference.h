// Textbook SGM reference shared by the SGM test and the sgm-preset integration test.
#pragma once

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/aggregation/sgm.h"
#include "stereo/core/cost_volume.h"

namespace stereo::aggregation::testing {

// Step r of every path: L(p) depends on L(p - r).
inline std::vector<std::pair<int, int>> Directions(int num_paths) {
  std::vector<std::pair<int, int>> d = {{0, 1}, {0, -1}, {1, 0}, {-1, 0}};
  if (num_paths >= 8) d.insert(d.end(), {{1, 1}, {1, -1}, {-1, 1}, {-1, -1}});
  if (num_paths >= 16) {
    d.insert(d.end(), {{1, 2}, {1, -2}, {-1, 2}, {-1, -2}, {2, 1}, {2, -1}, {-2, 1}, {-2, -1}});
  }
  return d;
}

// The integer cost the stage works on (rules of sgm.h), computed the obvious way.
inline std::vector<int64_t> IntegerCosts(const CostVolume& in, float scale) {
  std::vector<int64_t> c(in.num_elements());
  int64_t cmax = 0;
  std::vector<bool> computable(c.size(), true);
  for (size_t i = 0; i < c.size(); ++i) {
    const int y = static_cast<int>(i / (in.width() * in.num_disparities()));
    const int x = static_cast<int>(i / in.num_disparities() % in.width());
    const int k = static_cast<int>(i % in.num_disparities());
    const double v = in.Get(y, x, k);
    if (in.type() == CostType::kF32) {
      computable[i] = v < FLT_MAX;
      if (computable[i]) c[i] = std::min<int64_t>(65535, std::llround(std::max(v, 0.0) * scale));
    } else {
      computable[i] = v != in.WorstValue();
      c[i] = static_cast<int64_t>(v);
    }
    if (computable[i]) cmax = std::max(cmax, c[i]);
  }
  if (in.cost_bound() > 0) {  // a declared bound replaces the scanned maximum
    const double type_max = in.type() == CostType::kU8 ? 255.0 : 65535.0;
    cmax = static_cast<int64_t>(std::min(type_max, in.type() == CostType::kF32
                                                       ? std::nearbyint(in.cost_bound() * scale)
                                                       : std::floor(in.cost_bound())));
  }
  for (size_t i = 0; i < c.size(); ++i) c[i] = computable[i] ? std::min(c[i], cmax) : cmax;
  return c;
}

// Textbook SGM in int64, one full volume per path, summed.
inline std::vector<int64_t> NaiveSgm(const CostVolume& in, const cv::Mat& gray, const SgmOptions& o) {
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  const double unit = in.type() == CostType::kF32 ? o.float_scale : 1.0;
  const int64_t p1 = std::llround(o.p1 * unit), p2 = std::llround(o.p2 * unit);
  const std::vector<int64_t> c = IntegerCosts(in, o.float_scale);
  auto at = [&](int y, int x, int k) { return (static_cast<size_t>(y) * w + x) * nd + k; };
  std::vector<int64_t> sum(c.size(), 0), l(c.size());
  for (const auto& [dy, dx] : Directions(o.num_paths)) {
    for (int yi = 0; yi < h; ++yi) {
      const int y = dy >= 0 ? yi : h - 1 - yi;
      for (int xi = 0; xi < w; ++xi) {
        const int x = dx >= 0 ? xi : w - 1 - xi;
        const int py = y - dy, px = x - dx;
        if (py < 0 || py >= h || px < 0 || px >= w) {
          for (int k = 0; k < nd; ++k) l[at(y, x, k)] = c[at(y, x, k)];
          continue;
        }
        int64_t pen2 = p2;
        if (o.adaptive_p2) {
          const int diff = std::abs(static_cast<int>(gray.at<float>(y, x)) -
                                    static_cast<int>(gray.at<float>(py, px)));
          pen2 = std::max(p1, p2 / (diff + 1));
        }
        int64_t minp = INT64_MAX;
        for (int k = 0; k < nd; ++k) minp = std::min(minp, l[at(py, px, k)]);
        for (int k = 0; k < nd; ++k) {
          int64_t best = l[at(py, px, k)];
          if (k > 0) best = std::min(best, l[at(py, px, k - 1)] + p1);
          if (k + 1 < nd) best = std::min(best, l[at(py, px, k + 1)] + p1);
          best = std::min(best, minp + pen2);
          l[at(y, x, k)] = c[at(y, x, k)] + best - minp;
        }
      }
    }
    for (size_t i = 0; i < sum.size(); ++i) sum[i] += l[i];
  }
  return sum;
}

}  // namespace stereo::aggregation::testing
