#include "stereo/refine/interpolate.h"

#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {
namespace {

constexpr int kDirections[16][2] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},   {0, 1},  {-1, 2},
                                    {-1, 1}, {-2, 1},  {-1, 0},  {-2, -1}, {-1, -1}, {-1, -2},
                                    {0, -1}, {1, -2},  {1, -1},  {2, -1}};

// Fixed groups of directions run in parallel (a divisor of 16; independent of the thread count).
constexpr int kDirectionGroups = 2;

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
  // (min d) and the mismatch rule (min (colour, d)) are order-free: a fixed split of the 16
  // directions into kDirectionGroups groups runs in parallel, each group's candidates are kept
  // apart, and the groups' winners are combined by the same rule (so any thread count gives the
  // sequential result). Within a group each pass is a few simple operations per pixel.
  cv::Mat& input = buffers->input;  // sources are never pixels filled by this pass
  disparity->copyTo(input);
  const float* in = input.ptr<float>(0);
  const int n = width * height;
  buffers->groups.resize(kDirectionGroups);
  for (InterpolateBuffers::Group& g : buffers->groups) {
    g.nearest.resize(n);
    g.best.assign(n, DisparityMap::kInvalid);
    g.best_color.assign(n, 0.0f);
  }
  // Whether candidate (d, color) beats the current (best, best_color) of a pixel.
  auto better = [](bool mismatch, float d, float color, float best, float best_color) {
    if (!DisparityMap::IsValid(best)) return true;
    if (mismatch) return color < best_color || (color == best_color && d < best);
    return d < best;
  };
  constexpr int kDirectionsPerGroup = 16 / kDirectionGroups;
  ParallelFor(0, kDirectionGroups, 1, [&](int g0, int g1) {
    for (int group = g0; group < g1; ++group) {
      InterpolateBuffers::Group& g = buffers->groups[group];
      int* nearest = g.nearest.data();
      float* best = g.best.data();
      float* best_color = g.best_color.data();
      for (int di = group * kDirectionsPerGroup; di < (group + 1) * kDirectionsPerGroup; ++di) {
        const int dx = kDirections[di][0], dy = kDirections[di][1];
        // Visit order: p + dir before p.
        const int y_first = dy > 0 ? height - 1 : 0, y_step = dy > 0 ? -1 : 1;
        const int x_first = dx > 0 ? width - 1 : 0, x_step = dx > 0 ? -1 : 1;
        for (int y = y_first; y >= 0 && y < height; y += y_step) {
          for (int x = x_first; x >= 0 && x < width; x += x_step) {
            const int xx = x + dx, yy = y + dy;
            int found = -1;
            if (xx >= 0 && xx < width && yy >= 0 && yy < height) {
              const int q = yy * width + xx;
              found = DisparityMap::IsValid(in[q]) ? q : nearest[q];
            }
            nearest[y * width + x] = found;
          }
        }
        for (int y = 0; y < height; ++y) {
          const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
          for (int x = 0; x < width; ++x) {
            const int p = y * width + x;
            if (DisparityMap::IsValid(in[p]) || nearest[p] < 0) continue;
            const int q = nearest[p], qx = q % width, qy = q / width;
            const int steps = dx != 0 ? (qx - x) / dx : (qy - y) / dy;
            if (steps > options.max_steps) continue;
            const float d = in[q];
            const bool mismatch = classes != nullptr && classes[x] == kMismatch;
            const float color = mismatch ? internal::ColorL1(guide, y, x, qy, qx) : 0.0f;
            if (better(mismatch, d, color, best[p], best_color[p])) {
              best[p] = d;
              if (mismatch) best_color[p] = color;
            }
          }
        }
      }
    }
  });
  // Group 0 takes the other groups' winners by the same rule, in group order.
  float* best = buffers->groups[0].best.data();
  float* best_color = buffers->groups[0].best_color.data();
  for (int group = 1; group < kDirectionGroups; ++group) {
    const float* other = buffers->groups[group].best.data();
    const float* other_color = buffers->groups[group].best_color.data();
    for (int y = 0; y < height; ++y) {
      const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
      for (int x = 0; x < width; ++x) {
        const int p = y * width + x;
        if (!DisparityMap::IsValid(other[p])) continue;
        const bool mismatch = classes != nullptr && classes[x] == kMismatch;
        if (better(mismatch, other[p], other_color[p], best[p], best_color[p])) {
          best[p] = other[p];
          best_color[p] = other_color[p];
        }
      }
    }
  }
  for (int y = 0; y < height; ++y) {
    const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
    float* out_row = disparity->ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      if (DisparityMap::IsValid(in[y * width + x])) continue;
      const int cls = classes ? classes[x] : static_cast<int>(kOcclusion);
      if (options.only_classified && cls != kOcclusion && cls != kMismatch) continue;
      out_row[x] = best[y * width + x];
    }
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
