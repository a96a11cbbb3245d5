#include "stereo/refine/lr_check.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

void LeftRightCheck(const LrCheckOptions& options, const cv::Mat& disparity_right,
                    int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers) {
  const std::string stage = "lr_check";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  internal::CheckDisparityMat(disparity_right, stage, "disparity_right");
  const int width = disparity->cols, height = disparity->rows;
  internal::CheckSize(disparity_right, width, height, stage, "disparity_right");
  if (max_disparity <= min_disparity) {
    throw InvalidArgument(stage + ": empty disparity range [" + std::to_string(min_disparity) + ", " +
                          std::to_string(max_disparity) + ")");
  }
  outliers->create(height, width, CV_8UC1);
  const float max_diff = options.max_diff;

  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    // hit[x]: some right pixel maps back onto left x within max_diff (the mismatch test).
    std::vector<unsigned char> hit(width);
    for (int y = y_begin; y < y_end; ++y) {
      float* left = disparity->ptr<float>(y);
      const float* right = disparity_right.ptr<float>(y);
      unsigned char* classes = outliers->ptr<unsigned char>(y);
      std::fill(hit.begin(), hit.end(), 0);
      for (int xr = 0; xr < width; ++xr) {
        const float dr = right[xr];
        if (!DisparityMap::IsValid(dr)) continue;
        // Candidates c = x - xr with |c - dr| <= max_diff: a superset of whole numbers around dr,
        // clamped (in float, before any int cast, so huge learned values cannot overflow) to the
        // disparity range and to x inside the image; the exact test below decides. No branch in
        // the loop: the hit flags are or-ed (measured 9.5 -> 3 ms per KITTI frame).
        const float lo = std::max({std::ceil(dr - max_diff) - 1.0f, static_cast<float>(min_disparity),
                                   static_cast<float>(-xr)});
        const float hi = std::min({std::floor(dr + max_diff) + 1.0f, static_cast<float>(max_disparity - 1),
                                   static_cast<float>(width - 1 - xr)});
        if (!(lo <= hi)) continue;
        const int c_end = static_cast<int>(hi);
        for (int c = static_cast<int>(lo); c <= c_end; ++c) {
          hit[xr + c] |= static_cast<unsigned char>(std::fabs(static_cast<float>(c) - dr) <= max_diff);
        }
      }
      for (int x = 0; x < width; ++x) {
        const float d = left[x];
        bool consistent = false;
        if (DisparityMap::IsValid(d)) {
          const float xr = std::round(static_cast<float>(x) - d);
          if (xr >= 0.0f && xr < static_cast<float>(width)) {
            const float dr = right[static_cast<int>(xr)];
            consistent = DisparityMap::IsValid(dr) && std::fabs(d - dr) <= max_diff;
          }
        }
        if (consistent) {
          classes[x] = kConsistent;
        } else {
          left[x] = DisparityMap::kInvalid;
          classes[x] = hit[x] ? kMismatch : kOcclusion;
        }
      }
    }
  });
}

void LrCheckStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "lr_check", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(), "lr_check",
                      "disparity");
  LeftRightCheck(options_, frame->disparity_right.values, frame->min_disparity, frame->max_disparity,
                 &frame->disparity.values, &frame->outliers);
  if (frame->disparity.confidence.size() == frame->outliers.size() &&
      frame->disparity.confidence.type() == CV_32FC1) {
    // Rejected pixels have no confidence left.
    frame->disparity.confidence.setTo(0.0f, frame->outliers != kConsistent);
  }
}

}  // namespace stereo::refine
