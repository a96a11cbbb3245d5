// Private helpers shared by the refinement stages: argument checks and guide-image access.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include <cmath>

#include "stereo/core/cost_volume.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/image.h"

namespace stereo::refine::internal {

// Rows per ParallelFor chunk. Fixed, so chunk boundaries (and results) never depend on threads.
constexpr int kRowGrain = 8;

// Throws InvalidArgument unless `map` is a non-empty CV_32FC1 matrix. `what` names it.
void CheckDisparityMat(const cv::Mat& map, const std::string& stage, const std::string& what);
// Throws InvalidArgument unless `map` is width x height.
void CheckSize(const cv::Mat& map, int width, int height, const std::string& stage,
               const std::string& what);
// Throws InvalidArgument unless `outliers` is empty or a CV_8UC1 matrix of width x height.
void CheckOutliers(const cv::Mat& outliers, int width, int height, const std::string& stage);
// Throws InvalidArgument unless `guide` is a CV_32FC1 / CV_32FC3 matrix of width x height.
void CheckGuide(const cv::Mat& guide, int width, int height, const std::string& stage);

// std::round(v) for a float v (half away from zero), inline: the difference to the truncated
// value is exact (|v - trunc(v)| < 1, same sign), so the result is std::round's bit for bit,
// NaN and infinities included (GCC calls roundf for it, also for std::round of a float widened
// to double, whose result is the same integer).
inline float RoundHalfAway(float v) {
  const float t = std::trunc(v);
  return std::fabs(v - t) >= 0.5f ? t + std::copysign(1.0f, v) : t;
}

// Sum over channels of |a - b| between guide pixels (y0, x0) and (y1, x1) (8-bit scale), in
// channel order. std::fabs(a - b) is the same float as (a > b ? a - b : b - a) (b - a is
// exactly -(a - b)), without the branch that the data would mispredict; colour guides get the
// three channels unrolled.
inline float ColorL1(const cv::Mat& guide, int y0, int x0, int y1, int x1) {
  const int c = guide.channels();
  const float* a = guide.ptr<float>(y0) + x0 * c;
  const float* b = guide.ptr<float>(y1) + x1 * c;
  if (c == 3) return std::fabs(a[0] - b[0]) + std::fabs(a[1] - b[1]) + std::fabs(a[2] - b[2]);
  float sum = 0.0f;
  for (int k = 0; k < c; ++k) sum += std::fabs(a[k] - b[k]);
  return sum;
}

// Pixels ahead at which the stages that read one cost cell per pixel (at a disparity that
// varies) prefetch it: the hardware prefetchers cannot predict those reads.
constexpr int kPrefetchAhead = 24;

// Prefetches the cache line at p. GCC counts __builtin_prefetch as free of side effects, so a
// helper whose only effect is one is found `const` and its calls are deleted (GCC 12 emitted
// none of PrefetchCost's prefetches); an asm volatile prefetch is kept.
inline void PrefetchLine(const void* p) {
#if defined(__x86_64__) || defined(__i386__)
  asm volatile("prefetcht0 %0" : : "m"(*static_cast<const char*>(p)));
#else
  __builtin_prefetch(p);
#endif
}

// Prefetches the cost of pixel (y, x) at disparity d (rounded) of a float volume's data f32, when
// d is valid and inside the range; no effect on any result.
inline void PrefetchCost(const float* f32, const CostVolume& cost, int y, int x, float d) {
  if (!DisparityMap::IsValid(d)) return;
  const double k = static_cast<double>(RoundHalfAway(d)) - cost.min_disparity();
  if (!(k >= 0.0 && k < cost.num_disparities())) return;
  PrefetchLine(f32 + (static_cast<size_t>(y) * cost.width() + x) * cost.num_disparities() +
               static_cast<size_t>(k));
}

}  // namespace stereo::refine::internal
