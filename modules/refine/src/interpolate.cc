#include "stereo/refine/interpolate.h"

#include <algorithm>
#include <cstdint>
#include <type_traits>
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

  // For each direction, nearest[p] = the number of steps from p to the first valid pixel met
  // walking from p (or -1), by dynamic programming: nearest[p] = 1 if p + dir is valid, else
  // nearest[p + dir] + 1 (-1 stays -1). That is O(16 N) whatever the hole sizes, and equal to
  // walking step by step; the found pixel is p + steps * dir, so no pixel index is divided back
  // into its coordinates (four integer divisions per hole and direction before). Both the
  // occlusion rule (min d) and the mismatch rule (min (colour, d)) are order-free, so directions
  // can be processed one after the other. Only holes (invalid pixels) need nearest[] and a fill,
  // and the recursion only reads nearest[] of holes, so each direction walks the list of holes:
  // forwards or backwards so that p + dir comes before p (rows for dy != 0; within the row for
  // dy = 0). Single-threaded: each pass is a few simple operations per hole, cheaper than
  // waking threads 16 times.
  cv::Mat& input = buffers->input;  // sources are never pixels filled by this pass
  disparity->copyTo(input);
  const float* in = input.ptr<float>(0);
  const int n = width * height;
  std::vector<float>& best = buffers->best;
  std::vector<float>& best_color = buffers->best_color;
  std::vector<int>& holes = buffers->holes;
  std::vector<int>& hole_x = buffers->hole_x;
  std::vector<int>& hole_y = buffers->hole_y;
  holes.clear();
  hole_x.clear();
  hole_y.clear();
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (DisparityMap::IsValid(in[y * width + x])) continue;
      holes.push_back(y * width + x);
      hole_x.push_back(x);
      hole_y.push_back(y);
    }
  }
  // The winners are kept per hole (best[i] for holes[i]): only holes get one, so nothing of
  // image size is cleared per frame.
  best.assign(holes.size(), DisparityMap::kInvalid);
  best_color.assign(holes.size(), 0.0f);
  const int count = static_cast<int>(holes.size());
  // nearest[] holds 0 for a valid pixel (a hole's entry is -1 or >= 1), so the recursion's
  // "is p + dir valid, else its steps" is one read of one array (these reads miss the caches;
  // two arrays were read before), and int16 entries (every ray is shorter than 32767 steps up
  // to that image size) halve its footprint; larger images take int32 entries.
  auto run = [&](auto& nearest) {
    nearest.resize(n);
    for (int p = 0; p < n; ++p) nearest[p] = DisparityMap::IsValid(in[p]) ? 0 : -1;
    for (const auto& dir : kDirections) {
      const int dx = dir[0], dy = dir[1];
      const int offset = dy * width + dx;  // p + dir as a pixel index
      // p + dir must be visited before p: later rows first for dy > 0, later columns first for
      // dy = 0 and dx > 0 (the list is in raster order).
      const bool backwards = dy > 0 || (dy == 0 && dx > 0);
      for (int step = 0; step < count; ++step) {
        const int i = backwards ? count - 1 - step : step;
        const int p = holes[i], x = hole_x[i], y = hole_y[i];
        const int xx = x + dx, yy = y + dy;
        int steps = -1;
        if (xx >= 0 && xx < width && yy >= 0 && yy < height) {
          const int there = nearest[p + offset];
          steps = there < 0 ? -1 : there + 1;
        }
        nearest[p] = static_cast<std::remove_reference_t<decltype(nearest[p])>>(steps);
        if (steps < 0 || steps > options.max_steps) continue;
        const float d = in[p + steps * offset];
        const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
        if (classes != nullptr && classes[x] == kMismatch) {
          const float color = internal::ColorL1(guide, y, x, y + steps * dy, x + steps * dx);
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
  };
  if (std::max(width, height) <= 32767) {
    run(buffers->nearest);
  } else {
    run(buffers->nearest_wide);
  }
  for (int i = 0; i < count; ++i) {
    const int x = hole_x[i], y = hole_y[i];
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
