#include "stereo/refine/median.h"

#include <algorithm>
#include <cstdint>
#include <utility>

#include "median_blocks.h"
#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

cv::Mat MedianFilter(const MedianOptions& options, const cv::Mat& disparity) {
  ThrowIfInvalid(options, "median");
  internal::CheckDisparityMat(disparity, "median", "disparity");
  const int width = disparity.cols, height = disparity.rows, r = options.kernel / 2;
  cv::Mat out(height, width, CV_32FC1);
  // Median of the valid values of pixel (x, y)'s window clipped to the image, NaN if none.
  auto median_at = [&](int x, int y, float* values) {
    const float center = disparity.ptr<float>(y)[x];
    if (!options.fill_holes && !DisparityMap::IsValid(center)) return DisparityMap::kInvalid;
    int n = 0;
    for (int yy = std::max(0, y - r); yy <= std::min(height - 1, y + r); ++yy) {
      const float* row = disparity.ptr<float>(yy);
      for (int xx = std::max(0, x - r); xx <= std::min(width - 1, x + r); ++xx) {
        if (DisparityMap::IsValid(row[xx])) values[n++] = row[xx];
      }
    }
    if (n == 0) return DisparityMap::kInvalid;
    float* mid = values + n / 2;
    std::nth_element(values, mid, values + n);
    if (n % 2 == 1) return *mid;
    const float below = *std::max_element(values, mid);
    return (below + *mid) / 2.0f;
  };
  const median_internal::MedianBlock inside = median_internal::PickMedianBlock(options.kernel);
  // Rows the image's top or bottom clips: their own networks (pixel by pixel they took about as
  // long as all the other rows' blocks).
  const median_internal::MedianBlock border = median_internal::PickMedianBorderBlock(options.kernel);
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    float values[25];
    for (int y = y_begin; y < y_end; ++y) {
      float* out_row = out.ptr<float>(y);
      int x = 0;
      const median_internal::MedianBlock& block = y >= r && y + r < height ? inside : border;
      if (block.fn != nullptr) {
        // Windows with all their values finite (K * K inside the image, fewer in the clipped
        // rows): a register of pixels per selection network (the same median). Other blocks and
        // the clipped columns go pixel by pixel.
        for (; x < r; ++x) out_row[x] = median_at(x, y, values);
        for (; x + block.lanes + r <= width; x += block.lanes) {
          if (!block.fn(disparity, x, y, out_row + x)) {
            for (int i = x; i < x + block.lanes; ++i) out_row[i] = median_at(i, y, values);
          }
        }
        // The row's last inside pixels by one more block ending at width - r - 1 (it overlaps
        // the one before and writes the same medians there): pixel by pixel they took about as
        // long as all the blocks of the row.
        const int last_block = width - r - block.lanes;
        if (x < width - r && last_block >= r && block.fn(disparity, last_block, y, out_row + last_block)) {
          x = width - r;
        }
      }
      for (; x < width; ++x) out_row[x] = median_at(x, y, values);
    }
  });
  return out;
}

void MedianStage::Run(const Context&, StereoFrame* frame) const {
  frame->disparity.values = MedianFilter(options_, frame->disparity.values);
}

}  // namespace stereo::refine
