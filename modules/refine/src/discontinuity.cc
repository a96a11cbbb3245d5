#include "stereo/refine/discontinuity.h"

#include <cmath>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {
namespace {

// One pass along (dx, dy): reads `in`, writes `out` (a copy of `in` on entry).
void AdjustPass(float threshold, const CostVolume& cost, int dx, int dy, const cv::Mat& in,
                cv::Mat* out) {
  const int width = in.cols, height = in.rows;
  const bool lower_is_better = cost.polarity() == Polarity::kCost;
  const double worst = cost.WorstValue();
  auto better = [&](double a, double b) { return lower_is_better ? a < b : a > b; };
  const float* f32 = cost.type() == CostType::kF32 ? cost.data<float>() : nullptr;
  // Cost of pixel (x, y) at float disparity d; nullopt-like `false` when outside the volume.
  auto lookup = [&](int y, int x, float d, double* value) {
    const double k = std::round(static_cast<double>(d)) - cost.min_disparity();
    if (!(k >= 0.0 && k < cost.num_disparities())) return false;
    *value = f32 != nullptr  // the usual float volume: a direct read (Get converts per type)
                 ? f32[(static_cast<size_t>(y) * cost.width() + x) * cost.num_disparities() + static_cast<size_t>(k)]
                 : cost.Get(y, x, static_cast<int>(k));
    return true;
  };
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    for (int y = y_begin; y < y_end; ++y) {
      for (int x = 0; x < width; ++x) {
        if (f32 != nullptr && x + internal::kPrefetchAhead < width) {
          internal::PrefetchCost(f32, cost, y, x + internal::kPrefetchAhead, in.ptr<float>(y)[x + internal::kPrefetchAhead]);
        }
        const float d = in.ptr<float>(y)[x];
        if (!DisparityMap::IsValid(d)) continue;
        double own;
        if (!lookup(y, x, d, &own)) own = worst;
        bool found = false;
        double best = own;
        float best_d = d;
        for (int side : {-1, 1}) {
          const int nx = x + side * dx, ny = y + side * dy;
          if (nx < 0 || nx >= width || ny < 0 || ny >= height) continue;
          const float e = in.ptr<float>(ny)[nx];
          if (!DisparityMap::IsValid(e) || !(std::fabs(e - d) > threshold)) continue;
          double c;
          if (!lookup(y, x, e, &c)) continue;
          if (better(c, best)) {
            best = c;
            best_d = e;
            found = true;
          }
        }
        if (found) out->ptr<float>(y)[x] = best_d;
      }
    }
  });
}

}  // namespace

void AdjustDiscontinuities(const DiscontinuityOptions& options, const CostVolume& cost,
                           cv::Mat* disparity) {
  DiscontinuityBuffers buffers;
  AdjustDiscontinuities(options, cost, disparity, &buffers);
}

void AdjustDiscontinuities(const DiscontinuityOptions& options, const CostVolume& cost,
                           cv::Mat* disparity, DiscontinuityBuffers* buffers) {
  const std::string stage = "discontinuity";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  if (cost.empty()) throw InvalidArgument(stage + ": the cost volume is empty; a cost stage must run first");
  if (cost.width() != disparity->cols || cost.height() != disparity->rows) {
    throw InvalidArgument(stage + ": cost volume is " + std::to_string(cost.width()) + "x" +
                          std::to_string(cost.height()) + ", disparity is " +
                          std::to_string(disparity->cols) + "x" + std::to_string(disparity->rows));
  }
  cv::Mat& horizontal = buffers->horizontal;
  cv::Mat& vertical = buffers->vertical;
  disparity->copyTo(horizontal);
  AdjustPass(options.edge_threshold, cost, 1, 0, *disparity, &horizontal);
  horizontal.copyTo(vertical);
  AdjustPass(options.edge_threshold, cost, 0, 1, horizontal, &vertical);
  vertical.copyTo(*disparity);
}

void DiscontinuityStage::Run(const Context&, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AdjustDiscontinuities(options_, frame->cost, &frame->disparity.values, &buffers_);
}

}  // namespace stereo::refine
