// The KITTI devkit's background interpolation (see metrics.h for the exact rules). Working in
// NaN = invalid until the end, where leftovers become the devkit's -1.
#include <algorithm>

#include "stereo/base/error.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {

DisparityMap InterpolateBackground(const DisparityMap& estimate) {
  if (estimate.empty() || estimate.values.type() != CV_32FC1) {
    throw InvalidArgument("InterpolateBackground: expected a non-empty CV_32FC1 disparity map");
  }
  DisparityMap out;
  out.values = estimate.values.clone();
  const int width = out.width(), height = out.height();
  auto valid = [&](int y, int x) { return DisparityMap::IsValid(out.at(y, x)); };

  for (int y = 0; y < height; ++y) {
    float* row = out.values.ptr<float>(y);
    // Interior runs: bounded by valid pixels on both sides; take the farther (smaller) one,
    // since holes in a disparity map are mostly occluded background.
    int run = 0;
    for (int x = 0; x < width; ++x) {
      if (!DisparityMap::IsValid(row[x])) {
        ++run;
        continue;
      }
      const int first = x - run;
      if (run > 0 && first > 0) {
        const float fill = std::min(row[first - 1], row[x]);
        for (int u = first; u < x; ++u) row[u] = fill;
      }
      run = 0;
    }
    // Border runs: extend the first / last valid value outwards.
    int first_valid = 0;
    while (first_valid < width && !valid(y, first_valid)) ++first_valid;
    if (first_valid == width) continue;  // no valid pixel: left to the column pass
    for (int x = 0; x < first_valid; ++x) row[x] = row[first_valid];
    int last_valid = width - 1;
    while (!valid(y, last_valid)) --last_valid;
    for (int x = last_valid + 1; x < width; ++x) row[x] = row[last_valid];
  }

  for (int x = 0; x < width; ++x) {
    int first_valid = 0;
    while (first_valid < height && !valid(first_valid, x)) ++first_valid;
    if (first_valid == height) continue;
    for (int y = 0; y < first_valid; ++y) out.at(y, x) = out.at(first_valid, x);
    int last_valid = height - 1;
    while (!valid(last_valid, x)) --last_valid;
    for (int y = last_valid + 1; y < height; ++y) out.at(y, x) = out.at(last_valid, x);
  }

  // The devkit stores invalid as -1 and scores whatever value is left.
  for (int y = 0; y < height; ++y) {
    float* row = out.values.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      if (!DisparityMap::IsValid(row[x])) row[x] = -1.0f;
    }
  }
  return out;
}

}  // namespace stereo::metrics
