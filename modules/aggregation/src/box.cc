// Box mean with separable running sums: per block of rows, column sums of the (2r+1) rows are
// kept per (x, disparity) and updated by one row in and one row out; each output row is then a
// running sum along x over those column sums. Counts of computable cells run alongside.
#include "stereo/aggregation/box.h"

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "volume_access.h"

namespace stereo::aggregation {

namespace {

constexpr int kRowGrain = 16;

template <typename T>
void BoxTyped(const CostVolume& in, int r, CostVolume* out) {
  using Acc = std::conditional_t<std::is_floating_point_v<T>, double, int64_t>;
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  const T worst = static_cast<T>(in.WorstValue());
  const float out_worst = static_cast<float>(out->WorstValue());
  const size_t row = static_cast<size_t>(w) * nd;
  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    std::vector<Acc> col_sum(row, 0);
    std::vector<int32_t> col_cnt(row, 0);
    std::vector<Acc> run_sum(nd);
    std::vector<int32_t> run_cnt(nd);
    auto add_row = [&](int y, int sign) {
      if (y < 0 || y >= h) return;
      const T* src = in.pixel<T>(y, 0);
      for (size_t i = 0; i < row; ++i) {
        if (internal::Computable(src[i], worst)) {
          col_sum[i] += sign * static_cast<Acc>(src[i]);
          col_cnt[i] += sign;
        }
      }
    };
    for (int y = y0 - r; y <= y0 + r; ++y) add_row(y, 1);
    for (int y = y0; y < y1; ++y) {
      if (y > y0) {
        add_row(y + r, 1);
        add_row(y - r - 1, -1);
      }
      std::fill(run_sum.begin(), run_sum.end(), Acc{0});
      std::fill(run_cnt.begin(), run_cnt.end(), 0);
      auto add_col = [&](int x, int sign) {
        if (x < 0 || x >= w) return;
        const size_t base = static_cast<size_t>(x) * nd;
        for (int k = 0; k < nd; ++k) {
          run_sum[k] += sign * col_sum[base + k];
          run_cnt[k] += sign * col_cnt[base + k];
        }
      };
      for (int x = 0; x < r; ++x) add_col(x, 1);
      for (int x = 0; x < w; ++x) {
        add_col(x + r, 1);
        add_col(x - r - 1, -1);
        float* dst = out->pixel<float>(y, x);
        for (int k = 0; k < nd; ++k) {
          dst[k] = run_cnt[k] > 0
                       ? static_cast<float>(static_cast<double>(run_sum[k]) / run_cnt[k])
                       : out_worst;
        }
      }
    }
  });
}

}  // namespace

void AggregateBox(const Context& context, const CostVolume& in, const BoxOptions& options,
                  CostVolume* out) {
  ThrowIfInvalid(options, "box");
  if (in.empty()) throw InvalidArgument("box: the input cost volume is empty");
  if (out == &in) throw InvalidArgument("box: the output volume must not be the input volume");
  CheckMemoryBudget(context, in.num_elements() * sizeof(float),
                    "box output volume " + std::to_string(in.width()) + "x" +
                        std::to_string(in.height()) + "x" + std::to_string(in.num_disparities()) +
                        " float32");
  out->Reset(in.width(), in.height(), in.min_disparity(), in.num_disparities(), CostType::kF32,
             in.polarity());
  internal::DispatchType(in, [&](auto tag) { BoxTyped<decltype(tag)>(in, options.radius, out); });
}

void BoxStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AggregateBox(context, frame->cost, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
