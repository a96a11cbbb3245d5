#include "stereo/refine/interpolate.h"

#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"

namespace stereo::refine {
namespace {

constexpr int kDirections[16][2] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},   {0, 1},  {-1, 2},
                                    {-1, 1}, {-2, 1},  {-1, 0},  {-2, -1}, {-1, -1}, {-1, -2},
                                    {0, -1}, {1, -2},  {1, -1},  {2, -1}};

}  // namespace

void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity) {
  InterpolateBuffers buffers;
  InterpolateOutliers(options, guide, outliers, disparity, &buffers);
}

void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity, InterpolateBuffers* buffers) {
  const std::string stage = "interpolate";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  const int width = disparity->cols, height = disparity->rows;
  internal::CheckOutliers(outliers, width, height, stage);
  if (options.only_classified && outliers.empty()) {
    throw InvalidArgument(stage + ": only_classified=true needs the outliers map; run lr_check first");
  }
  if (!outliers.empty()) internal::CheckGuide(guide, width, height, stage);

  // For each direction, nearest[p] = index of the first valid pixel met walking from p (or -1),
  // by dynamic programming: nearest[p] = p + dir if that is valid, else nearest[p + dir]. That is
  // O(16 N) whatever the hole sizes, and equal to walking step by step. Both the occlusion rule
  // (min d) and the mismatch rule (min (colour, d)) are order-free, so directions can be
  // processed one after the other. Only holes (invalid pixels) need nearest[] and a fill, and
  // the recursion only reads nearest[] of holes, so each direction walks the list of holes:
  // forwards or backwards so that p + dir comes before p (rows for dy != 0; within the row for
  // dy = 0). Single-threaded: each pass is a few simple operations per hole, cheaper than
  // waking threads 16 times.
  cv::Mat& input = buffers->input;  // sources are never pixels filled by this pass
  disparity->copyTo(input);
  const float* in = input.ptr<float>(0);
  const int n = width * height;
  std::vector<int>& nearest = buffers->nearest;
  std::vector<float>& best = buffers->best;
  std::vector<float>& best_color = buffers->best_color;
  std::vector<int>& holes = buffers->holes;
  nearest.resize(n);
  holes.clear();
  for (int p = 0; p < n; ++p) {
    if (!DisparityMap::IsValid(in[p])) holes.push_back(p);
  }
  // The winners are kept per hole (best[i] for holes[i]): only holes get one, so nothing of
  // image size is cleared per frame.
  best.assign(holes.size(), DisparityMap::kInvalid);
  best_color.assign(holes.size(), 0.0f);
  for (const auto& dir : kDirections) {
    const int dx = dir[0], dy = dir[1];
    // p + dir must be visited before p: later rows first for dy > 0, later columns first for
    // dy = 0 and dx > 0 (the list is in raster order).
    const bool backwards = dy > 0 || (dy == 0 && dx > 0);
    const int count = static_cast<int>(holes.size());
    for (int step = 0; step < count; ++step) {
      const int i = backwards ? count - 1 - step : step;
      const int p = holes[i];
      const int x = p % width, y = p / width;
      const int xx = x + dx, yy = y + dy;
      int found = -1;
      if (xx >= 0 && xx < width && yy >= 0 && yy < height) {
        const int q = yy * width + xx;
        found = DisparityMap::IsValid(in[q]) ? q : nearest[q];
      }
      nearest[p] = found;
      if (found < 0) continue;
      const int q = found, qx = q % width, qy = q / width;
      const int steps = dx != 0 ? (qx - x) / dx : (qy - y) / dy;
      if (steps > options.max_steps) continue;
      const float d = in[q];
      const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
      if (classes != nullptr && classes[x] == kMismatch) {
        const float color = internal::ColorL1(guide, y, x, qy, qx);
        if (!DisparityMap::IsValid(best[i]) || color < best_color[i] ||
            (color == best_color[i] && d < best[i])) {
          best[i] = d;
          best_color[i] = color;
        }
      } else if (!DisparityMap::IsValid(best[i]) || d < best[i]) {
        best[i] = d;
      }
    }
  }
  const int count = static_cast<int>(holes.size());
  for (int i = 0; i < count; ++i) {
    const int p = holes[i], x = p % width, y = p / width;
    const int cls = outliers.empty() ? static_cast<int>(kOcclusion) : outliers.ptr<unsigned char>(y)[x];
    if (options.only_classified && cls != kOcclusion && cls != kMismatch) continue;
    disparity->ptr<float>(y)[x] = best[i];
  }
}

void InterpolateStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "interpolate", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(),
                      "interpolate", "disparity");
  std::lock_guard<std::mutex> lock(mutex_);
  InterpolateOutliers(options_, frame->left.pixels, frame->outliers, &frame->disparity.values,
                      &buffers_);
}

}  // namespace stereo::refine
