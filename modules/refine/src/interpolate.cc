#include "stereo/refine/interpolate.h"

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/error.h"
#include "stereo/core/frame.h"
#include "stereo/core/parallel.h"

namespace stereo::refine {
namespace {

constexpr int kDirections[16][2] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},   {0, 1},  {-1, 2},
                                    {-1, 1}, {-2, 1},  {-1, 0},  {-2, -1}, {-1, -1}, {-1, -2},
                                    {0, -1}, {1, -2},  {1, -1},  {2, -1}};

}  // namespace

bool InterpolateOptions::IsValid(std::string* error) const {
  if (max_steps < 1 || max_steps > 100000) {
    *error = "max_steps must be in 1..100000, got " + std::to_string(max_steps);
    return false;
  }
  return true;
}

void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity) {
  const std::string stage = "interpolate";
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(stage + ": " + error);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  const int width = disparity->cols, height = disparity->rows;
  internal::CheckOutliers(outliers, width, height, stage);
  if (options.only_classified && outliers.empty()) {
    throw InvalidArgument(stage + ": only_classified=true needs the outliers map; run lr_check first");
  }
  if (!outliers.empty()) internal::CheckGuide(guide, width, height, stage);

  const cv::Mat input = disparity->clone();  // sources are never pixels filled by this pass
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    for (int y = y_begin; y < y_end; ++y) {
      const float* in_row = input.ptr<float>(y);
      float* out_row = disparity->ptr<float>(y);
      const unsigned char* classes = outliers.empty() ? nullptr : outliers.ptr<unsigned char>(y);
      for (int x = 0; x < width; ++x) {
        if (DisparityMap::IsValid(in_row[x])) continue;
        const int cls = classes ? classes[x] : static_cast<int>(kOcclusion);
        if (options.only_classified && cls != kOcclusion && cls != kMismatch) continue;
        float best = DisparityMap::kInvalid;
        float best_color = 0.0f;
        for (const auto& dir : kDirections) {
          int xx = x, yy = y;
          for (int step = 0; step < options.max_steps; ++step) {
            xx += dir[0];
            yy += dir[1];
            if (xx < 0 || xx >= width || yy < 0 || yy >= height) break;
            const float d = input.ptr<float>(yy)[xx];
            if (!DisparityMap::IsValid(d)) continue;
            if (cls == kMismatch) {
              const float color = internal::ColorL1(guide, y, x, yy, xx);
              if (!DisparityMap::IsValid(best) || color < best_color ||
                  (color == best_color && d < best)) {
                best = d;
                best_color = color;
              }
            } else if (!DisparityMap::IsValid(best) || d < best) {
              best = d;
            }
            break;
          }
        }
        out_row[x] = best;
      }
    }
  });
}

void InterpolateStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "interpolate", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(),
                      "interpolate", "disparity");
  InterpolateOutliers(options_, frame->left.pixels, frame->outliers, &frame->disparity.values);
}

}  // namespace stereo::refine
