// Private to median.cc: the vector forms of the median filter for windows inside the image,
// one selection network per register of pixels (8 with AVX2, 16 with AVX-512), chosen at run
// time like the other kernels (stereo/core/simd.h).
#pragma once

#include <opencv2/core.hpp>

namespace stereo::refine::median_internal {

// Medians of the `lanes` pixels (x0 .. x0 + lanes - 1, y) whose K x K windows lie inside the
// image into out[0, lanes); false (and nothing written) when any window value is NaN or
// infinite, which the scalar path handles. Every value counts (n = K * K is odd), so the median
// is the one nth_element picks.
using MedianBlockFn = bool (*)(const cv::Mat& disparity, int x0, int y, float* out);

struct MedianBlock {
  MedianBlockFn fn = nullptr;  // null: no vector form on this CPU / build
  int lanes = 0;
};

// The widest form ActiveSimd() allows for kernel 3 or 5.
MedianBlock PickMedianBlock(int kernel);
// The same for the rows whose windows the image's top or bottom clips (columns inside): fn's y
// is the pixels' row, the window rows [max(0, y - r), min(rows - 1, y + r)]; an even count of
// values gives the mean of the two middle ones, as nth_element's path. AVX-512 only (null
// otherwise).
MedianBlock PickMedianBorderBlock(int kernel);

}  // namespace stereo::refine::median_internal
