#include "stereo/refine/subpixel_enhance.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "refine_util.h"
#include "subpixel_rows.h"
#include "stereo/core/simd.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

int SubpixelEnhance(const CostVolume& cost, cv::Mat* disparity) {
  const std::string stage = "subpixel_enhance";
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  if (cost.empty()) throw InvalidArgument(stage + ": the cost volume is empty; a cost stage must run first");
  const int width = disparity->cols, height = disparity->rows;
  if (cost.width() != width || cost.height() != height) {
    throw InvalidArgument(stage + ": cost volume is " + std::to_string(cost.width()) + "x" +
                          std::to_string(cost.height()) + ", disparity is " + std::to_string(width) +
                          "x" + std::to_string(height));
  }
  const bool lower_is_better = cost.polarity() == Polarity::kCost;
  const int num = cost.num_disparities();
  const float* f32 = cost.type() == CostType::kF32 ? cost.data<float>() : nullptr;
  // AVX-512 on a float volume: 16 pixels per step with the three costs gathered (the scalar
  // loop called roundf twice per pixel and waited on one cost line at a time).
  const bool vector_rows = f32 != nullptr && ActiveSimd() == SimdLevel::kAvx512 &&
                           internal::SubpixelRowAvx512Fits(cost.min_disparity(), num);
  std::vector<int> refined_per_chunk((height + internal::kRowGrain - 1) / internal::kRowGrain, 0);
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    int refined = 0;
    for (int y = y_begin; y < y_end; ++y) {
      float* row = disparity->ptr<float>(y);
      if (vector_rows) {
        refined += internal::SubpixelRowAvx512(f32 + static_cast<size_t>(y) * width * num, width, num,
                                               cost.min_disparity(), lower_is_better, row);
        continue;
      }
      for (int x = 0; x < width; ++x) {
        if (f32 != nullptr && x + internal::kPrefetchAhead < width) {
          internal::PrefetchCost(f32, cost, y, x + internal::kPrefetchAhead, row[x + internal::kPrefetchAhead]);
        }
        if (!DisparityMap::IsValid(row[x])) continue;
        const double kd = static_cast<double>(internal::RoundHalfAway(row[x])) - cost.min_disparity();
        if (!(kd >= 1.0 && kd <= num - 2)) continue;
        const int k = static_cast<int>(kd);
        double minus, centre, plus;
        if (f32 != nullptr) {  // the usual float volume: direct reads (Get converts per type)
          const float* c = f32 + (static_cast<size_t>(y) * width + x) * num + k;
          minus = c[-1];
          centre = c[0];
          plus = c[1];
        } else {
          minus = cost.Get(y, x, k - 1);
          centre = cost.Get(y, x, k);
          plus = cost.Get(y, x, k + 1);
        }
        const double denom = minus + plus - 2.0 * centre;
        if (lower_is_better ? !(denom > 0.0) : !(denom < 0.0)) continue;
        const double offset = std::clamp((minus - plus) / (2.0 * denom), -0.5, 0.5);
        row[x] = static_cast<float>(cost.min_disparity() + k + offset);
        ++refined;
      }
    }
    refined_per_chunk[y_begin / internal::kRowGrain] = refined;
  });
  int total = 0;
  for (int r : refined_per_chunk) total += r;
  return total;
}

void SubpixelEnhanceStage::Run(const Context&, StereoFrame* frame) const {
  SubpixelEnhance(frame->cost, &frame->disparity.values);
}

}  // namespace stereo::refine
