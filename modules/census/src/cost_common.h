// Shared checks and helpers of the cost stages (private to stereo::census).
#pragma once

#include <algorithm>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"

namespace stereo::census {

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

// Validates a truncation option (finite, >= 0; 0 = none) for IsValid() messages.
bool CheckTrunc(const char* key, float value, std::string* error);

// Writes `value` to out[0, k_begin) and out[k_end, n).
template <typename T>
inline void FillOutside(T* out, int k_begin, int k_end, int n, T value) {
  std::fill(out, out + k_begin, value);
  std::fill(out + k_end, out + n, value);
}

}  // namespace stereo::census
