// Shared checks and row helpers of the cost stages (stereo::census, stereo::costs, and the
// baselines' input checks); they live here, below those modules, so none depends on another for them.
#pragma once

#include <algorithm>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/base/parallel.h"

namespace stereo::support {

// Rows per ParallelFor chunk. Fixed, so the work split never depends on the thread count.
constexpr int kRowGrain = 4;

// Throws InvalidArgument unless left/right are non-empty, equally sized, have the same 1 or 3
// channels, and num_disparities > 0. `stage` prefixes the message.
void CheckPair(const Image& left, const Image& right, int num_disparities, const std::string& stage);

// Throws InvalidArgument if the image is smaller than a w x h window.
void CheckWindow(const Image& image, int w, int h, const std::string& stage);

// Checks the memory budget for a width x height x num_disparities volume of `type`, then reshapes
// `cost` (reusing its buffer) with Polarity::kCost.
void PrepareVolume(const Context& context, int width, int height, int min_disparity,
                   int num_disparities, CostType type, const std::string& stage, CostVolume* cost);

// Disparity indices k in [*k_begin, *k_end) for which x - (min_disparity + k) lies in [0, width).
// The range may be empty (*k_begin >= *k_end).
inline void ValidIndexRange(int x, int width, int min_disparity, int num_disparities,
                            int* k_begin, int* k_end) {
  *k_begin = std::clamp(x - min_disparity - width + 1, 0, num_disparities);
  *k_end = std::clamp(x - min_disparity + 1, 0, num_disparities);
  if (*k_end < *k_begin) *k_end = *k_begin;
}

// Channels of a canonical image as separate CV_32FC1 planes.
std::vector<cv::Mat> Planes(const Image& image);

// Copies row y of every plane, reversed, into out (plane p at out[p * width]): out[W-1-x] = I(x).
// For a fixed left pixel x the matches x - d of consecutive disparities are then consecutive in
// memory (index W-1-x+d), so the per-disparity inner loops vectorise with contiguous writes.
void ReversedRows(const std::vector<cv::Mat>& planes, int y, std::vector<float>* out);

// Writes `value` to out[0, k_begin) and out[k_end, n).
template <typename T>
inline void FillOutside(T* out, int k_begin, int k_end, int n, T value) {
  std::fill(out, out + k_begin, value);
  std::fill(out + k_end, out + n, value);
}

// Calls row(y, rrev) for every row of a volume `height` rows tall: rows in chunks of kRowGrain
// (ParallelFor), rrev holding the right planes' row y reversed (ReversedRows). For a stage
// whose row kernel is chosen at run time (a target-attributed function cannot be a lambda).
template <typename Row>
void ForEachCostRow(const std::vector<cv::Mat>& right_planes, int height, Row row) {
  ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
    std::vector<float> rrev;
    for (int y = y0; y < y1; ++y) {
      ReversedRows(right_planes, y, &rrev);
      row(y, static_cast<const float*>(rrev.data()));
    }
  });
}

// Left pixel x's cost curve `out` of a row: the cells whose match x - d falls outside the right
// image set to `worst`, the computable range [*k_begin, *k_end), and the pointer r into the
// reversed rows with r[p * width + k] = right plane p at x - (min_disparity + k).
inline const float* BeginCostCurve(const float* rrev, int x, int width, int min_disparity, int num_disparities,
                                   float worst, float* out, int* k_begin, int* k_end) {
  ValidIndexRange(x, width, min_disparity, num_disparities, k_begin, k_end);
  FillOutside(out, *k_begin, *k_end, num_disparities, worst);
  return rrev + (width - 1 - x + min_disparity);
}

// Visits every pixel's cost curve of a float volume shaped by PrepareVolume, row by row as
// ForEachCostRow, each curve begun by BeginCostCurve. Then
//   curve(y, x, out, k_begin, k_end, r)
// fills out[k_begin, k_end), where r[p * width + k] is right plane p at x - (min_disparity + k).
template <typename Curve>
void ForEachCostCurve(const std::vector<cv::Mat>& right_planes, int min_disparity, float worst,
                      CostVolume* cost, Curve curve) {
  const int width = cost->width(), num_disparities = cost->num_disparities();
  ForEachCostRow(right_planes, cost->height(), [&](int y, const float* rrev) {
    for (int x = 0; x < width; ++x) {
      float* out = cost->pixel<float>(y, x);
      int kb, ke;
      const float* r = BeginCostCurve(rrev, x, width, min_disparity, num_disparities, worst, out, &kb, &ke);
      curve(y, x, out, kb, ke, r);
    }
  });
}

}  // namespace stereo::support
