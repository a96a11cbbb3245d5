#include "stereo/refine/speckle.h"

#include <cmath>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"

namespace stereo::refine {

int FilterSpeckles(const SpeckleOptions& options, cv::Mat* disparity, cv::Mat* outliers) {
  ThrowIfInvalid(options, "speckle");
  internal::CheckDisparityMat(*disparity, "speckle", "disparity");
  const int width = disparity->cols, height = disparity->rows;
  const bool classify = outliers != nullptr && !outliers->empty();
  if (classify) internal::CheckOutliers(*outliers, width, height, "speckle");
  if (options.size <= 1) return 0;

  // Sequential flood fill: labelling is cheap next to matching, and a single pass keeps it simple.
  const size_t n = static_cast<size_t>(width) * height;
  std::vector<unsigned char> visited(n, 0);
  std::vector<int> stack, region;
  int removed = 0;
  auto value = [&](int i) { return disparity->ptr<float>(i / width)[i % width]; };
  for (int start = 0; start < static_cast<int>(n); ++start) {
    if (visited[start] || !DisparityMap::IsValid(value(start))) continue;
    region.clear();
    stack.assign(1, start);
    visited[start] = 1;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      region.push_back(i);
      const int x = i % width, y = i / width;
      const float d = value(i);
      const int neighbours[4] = {x > 0 ? i - 1 : -1, x + 1 < width ? i + 1 : -1,
                                 y > 0 ? i - width : -1, y + 1 < height ? i + width : -1};
      for (int j : neighbours) {
        if (j < 0 || visited[j]) continue;
        const float e = value(j);
        if (DisparityMap::IsValid(e) && std::fabs(e - d) <= options.range) {
          visited[j] = 1;
          stack.push_back(j);
        }
      }
    }
    if (static_cast<int>(region.size()) < options.size) {
      for (int i : region) {
        disparity->ptr<float>(i / width)[i % width] = DisparityMap::kInvalid;
        if (classify) outliers->ptr<unsigned char>(i / width)[i % width] = kMismatch;
      }
      removed += static_cast<int>(region.size());
    }
  }
  return removed;
}

void SpeckleStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "speckle", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(), "speckle",
                      "disparity");
  FilterSpeckles(options_, &frame->disparity.values, &frame->outliers);
}

}  // namespace stereo::refine
