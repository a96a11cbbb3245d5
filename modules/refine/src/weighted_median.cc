#include "stereo/refine/weighted_median.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

cv::Mat WeightedMedianFilter(const WeightedMedianOptions& options, const cv::Mat& guide,
                             const cv::Mat& disparity) {
  const std::string stage = "weighted_median";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(disparity, stage, "disparity");
  const int width = disparity.cols, height = disparity.rows, r = options.radius;
  internal::CheckGuide(guide, width, height, stage);
  const int channels = guide.channels();
  const double color_scale = 1.0 / (2.0 * options.sigma_color * options.sigma_color);
  const double space_scale = 1.0 / (2.0 * options.sigma_space * options.sigma_space);

  cv::Mat out(height, width, CV_32FC1);
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    std::vector<std::pair<float, double>> samples;
    samples.reserve((2 * r + 1) * (2 * r + 1));
    for (int y = y_begin; y < y_end; ++y) {
      const float* in_row = disparity.ptr<float>(y);
      float* out_row = out.ptr<float>(y);
      for (int x = 0; x < width; ++x) {
        if (!options.fill_holes && !DisparityMap::IsValid(in_row[x])) {
          out_row[x] = DisparityMap::kInvalid;
          continue;
        }
        const float* centre = guide.ptr<float>(y) + x * channels;
        samples.clear();
        for (int yy = std::max(0, y - r); yy <= std::min(height - 1, y + r); ++yy) {
          const float* row = disparity.ptr<float>(yy);
          const float* colors = guide.ptr<float>(yy);
          for (int xx = std::max(0, x - r); xx <= std::min(width - 1, x + r); ++xx) {
            if (!DisparityMap::IsValid(row[xx])) continue;
            double color2 = 0.0;
            for (int c = 0; c < channels; ++c) {
              const double diff = static_cast<double>(colors[xx * channels + c]) - centre[c];
              color2 += diff * diff;
            }
            const double space2 = static_cast<double>((xx - x) * (xx - x) + (yy - y) * (yy - y));
            samples.emplace_back(row[xx], std::exp(-color2 * color_scale - space2 * space_scale));
          }
        }
        if (samples.empty()) {
          out_row[x] = DisparityMap::kInvalid;
          continue;
        }
        std::sort(samples.begin(), samples.end());
        double total = 0.0;
        for (const auto& s : samples) total += s.second;
        double cumulative = 0.0;
        float median = samples.back().first;
        for (const auto& s : samples) {
          cumulative += s.second;
          if (2.0 * cumulative >= total) {
            median = s.first;
            break;
          }
        }
        out_row[x] = median;
      }
    }
  });
  return out;
}

void WeightedMedianStage::Run(const Context&, StereoFrame* frame) const {
  frame->disparity.values =
      WeightedMedianFilter(options_, frame->left.pixels, frame->disparity.values);
}

}  // namespace stereo::refine
