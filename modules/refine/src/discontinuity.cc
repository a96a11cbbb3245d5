#include "stereo/refine/discontinuity.h"

#include <algorithm>
#include <cmath>
#include <vector>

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
  // Whether neighbour value e makes p (value d) an edge pixel with e as a candidate.
  auto is_candidate = [&](float d, float e) {
    return DisparityMap::IsValid(e) && std::fabs(e - d) > threshold;
  };
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    // Edge pixels of a row (a valid pixel with a candidate neighbour): only they read the cost
    // volume, so they are listed first and their cells prefetched a few list entries ahead
    // (most pixels are no edge, and a prefetch per pixel would fetch their cells for nothing).
    std::vector<int> edges;
    for (int y = y_begin; y < y_end; ++y) {
      const float* row = in.ptr<float>(y);
      const float* before = dy != 0 && y > 0 ? in.ptr<float>(y - 1) : nullptr;
      const float* after = dy != 0 && y + 1 < height ? in.ptr<float>(y + 1) : nullptr;
      // Neighbour values along the pass, NaN (never a candidate) outside the image.
      auto neighbour = [&](int x, int side) {
        if (dx != 0) {
          const int nx = x + side;
          return nx >= 0 && nx < width ? row[nx] : DisparityMap::kInvalid;
        }
        const float* r = side < 0 ? before : after;
        return r != nullptr ? r[x] : DisparityMap::kInvalid;
      };
      edges.clear();
      for (int x = 0; x < width; ++x) {
        const float d = row[x];
        if (!DisparityMap::IsValid(d)) continue;
        if (is_candidate(d, neighbour(x, -1)) || is_candidate(d, neighbour(x, 1))) edges.push_back(x);
      }
      auto prefetch = [&](int x) {
        const float d = row[x];
        internal::PrefetchCost(f32, cost, y, x, d);
        for (int side : {-1, 1}) {
          const float e = neighbour(x, side);
          if (is_candidate(d, e)) internal::PrefetchCost(f32, cost, y, x, e);
        }
      };
      const int num_edges = static_cast<int>(edges.size());
      if (f32 != nullptr) {
        for (int i = 0; i < std::min(num_edges, internal::kPrefetchAhead); ++i) prefetch(edges[i]);
      }
      for (int i = 0; i < num_edges; ++i) {
        if (f32 != nullptr && i + internal::kPrefetchAhead < num_edges) prefetch(edges[i + internal::kPrefetchAhead]);
        const int x = edges[i];
        const float d = row[x];
        // p's own cost is needed only against a candidate inside the range: read then.
        bool have_own = false;
        bool found = false;
        double best = 0.0;
        float best_d = d;
        for (int side : {-1, 1}) {
          const float e = neighbour(x, side);
          if (!is_candidate(d, e)) continue;
          double c;
          if (!lookup(y, x, e, &c)) continue;
          if (!have_own) {
            if (!lookup(y, x, d, &best)) best = worst;
            have_own = true;
          }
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
