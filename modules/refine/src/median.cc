#include "stereo/refine/median.h"

#include <algorithm>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

namespace stereo::refine {

bool MedianOptions::IsValid(std::string* error) const {
  if (kernel != 3 && kernel != 5) {
    *error = "k must be 3 or 5, got " + std::to_string(kernel);
    return false;
  }
  return true;
}

cv::Mat MedianFilter(const MedianOptions& options, const cv::Mat& disparity) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("median: " + error);
  internal::CheckDisparityMat(disparity, "median", "disparity");
  const int width = disparity.cols, height = disparity.rows, r = options.kernel / 2;
  cv::Mat out(height, width, CV_32FC1);
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    float values[25];
    for (int y = y_begin; y < y_end; ++y) {
      const float* in_row = disparity.ptr<float>(y);
      float* out_row = out.ptr<float>(y);
      for (int x = 0; x < width; ++x) {
        if (!options.fill_holes && !DisparityMap::IsValid(in_row[x])) {
          out_row[x] = DisparityMap::kInvalid;
          continue;
        }
        int n = 0;
        for (int yy = std::max(0, y - r); yy <= std::min(height - 1, y + r); ++yy) {
          const float* row = disparity.ptr<float>(yy);
          for (int xx = std::max(0, x - r); xx <= std::min(width - 1, x + r); ++xx) {
            if (DisparityMap::IsValid(row[xx])) values[n++] = row[xx];
          }
        }
        if (n == 0) {
          out_row[x] = DisparityMap::kInvalid;
          continue;
        }
        float* mid = values + n / 2;
        std::nth_element(values, mid, values + n);
        if (n % 2 == 1) {
          out_row[x] = *mid;
        } else {
          const float below = *std::max_element(values, mid);
          out_row[x] = (below + *mid) / 2.0f;
        }
      }
    }
  });
  return out;
}

void MedianStage::Run(const Context&, StereoFrame* frame) const {
  frame->disparity.values = MedianFilter(options_, frame->disparity.values);
}

}  // namespace stereo::refine
