#include "stereo/refine/fill.h"

#include <algorithm>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

void FillHoles(const FillOptions& options, const cv::Mat& guide, const cv::Mat& outliers,
               cv::Mat* disparity) {
  const std::string stage = "fill";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  const int width = disparity->cols, height = disparity->rows;
  internal::CheckOutliers(outliers, width, height, stage);
  if (options.only_classified && outliers.empty()) {
    throw InvalidArgument(stage + ": only_classified=true needs the outliers map; run lr_check first");
  }
  const bool use_color = !outliers.empty() && options.mismatch == MismatchFill::kColor;
  if (use_color) internal::CheckGuide(guide, width, height, stage);

  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    std::vector<float> row(width);
    std::vector<int> left_of(width), right_of(width);  // nearest valid index, -1 = none
    for (int y = y_begin; y < y_end; ++y) {
      float* out = disparity->ptr<float>(y);
      std::copy(out, out + width, row.begin());
      int last = -1;
      for (int x = 0; x < width; ++x) {
        left_of[x] = last;
        if (DisparityMap::IsValid(row[x])) last = x;
      }
      last = -1;
      for (int x = width - 1; x >= 0; --x) {
        right_of[x] = last;
        if (DisparityMap::IsValid(row[x])) last = x;
      }
      const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
      for (int x = 0; x < width; ++x) {
        if (DisparityMap::IsValid(row[x])) continue;
        const int cls = classes ? classes[x] : static_cast<int>(kOcclusion);
        if (options.only_classified && cls != kOcclusion && cls != kMismatch) continue;
        const int l = left_of[x], r = right_of[x];
        if (l < 0 && r < 0) continue;
        if (l < 0 || r < 0) {
          out[x] = row[l < 0 ? r : l];
          continue;
        }
        const float dl = row[l], dr = row[r];
        if (cls != kMismatch) {
          out[x] = std::min(dl, dr);
        } else if (use_color) {
          const float cl = internal::ColorL1(guide, y, x, y, l);
          const float cr = internal::ColorL1(guide, y, x, y, r);
          out[x] = cl < cr ? dl : cr < cl ? dr : std::min(dl, dr);
        } else {
          out[x] = dl + (dr - dl) * static_cast<float>(x - l) / static_cast<float>(r - l);
        }
      }
    }
  });
}

void FillStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "fill", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(), "fill",
                      "disparity");
  FillHoles(options_, frame->left.pixels, frame->outliers, &frame->disparity.values);
}

}  // namespace stereo::refine
