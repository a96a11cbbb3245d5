// The inverse of broadcasting: summing a gradient down to an operand's shape, optionally of a
// product computed on the fly (Mul's backward), in parallel with a fixed summation order.
#include <algorithm>
#include <vector>

#include "op_util.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::detail {
namespace {

// Element i of the summed quantity: g[i], or g[i] * h[i] rounded to T exactly as Mul rounds it.
template <typename T, bool kProduct>
struct Elements {
  const T* g;
  const T* h;  // the factor (kProduct only)
  T operator()(int64_t i) const {
    if constexpr (kProduct) return g[i] * h[i];
    return g[i];
  }
};

// The gradient (layout.full) is walked in runs against the target (the broadcast operand):
// a constant run is a reduction into one target element, any other run an elementwise add.
template <typename T, bool kProduct>
void SumRuns(const Elements<T, kProduct>& x, const BroadcastRuns& layout, T* o) {
  const int64_t run = layout.run;
  if (layout.constant) {
    // Each run's total in parallel (8 interleaved double partial sums, a fixed order), then the
    // totals are added to their targets in run order: the result of the sequential loop.
    std::vector<double> totals(static_cast<size_t>(layout.runs));
    const int grain = static_cast<int>(std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(run, 1)));
    ParallelFor(0, ToInt(layout.runs, "SumToShape"), grain, [&](int b, int e) {
      for (int64_t r = b; r < e; ++r) {
        const int64_t base = r * run;
        double partial[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        int64_t i = 0;
        for (; i + 8 <= run; i += 8) {
          for (int j = 0; j < 8; ++j) partial[j] += static_cast<double>(x(base + i + j));
        }
        double total = 0.0;
        for (; i < run; ++i) total += static_cast<double>(x(base + i));
        for (double p : partial) total += p;
        totals[r] = total;
      }
    });
    for (int64_t r = 0; r < layout.runs; ++r) {
      T& target = o[layout.Offset(r)];
      target = static_cast<T>(static_cast<double>(target) + totals[r]);
    }
    return;
  }
  // Elementwise adds: split the run's positions across threads; every target element still
  // receives its runs in run order.
  ParallelFor(0, ToInt(run, "SumToShape"), kElementwiseGrain, [&](int b, int e) {
    for (int64_t r = 0; r < layout.runs; ++r) {
      T* orow = o + layout.Offset(r);
      const int64_t base = r * run;
      for (int64_t i = b; i < e; ++i) orow[i] += x(base + i);
    }
  });
}

Tensor SumElementsToShape(const Tensor& grad, const Tensor& factor, const Shape& shape) {
  Tensor out = Tensor::Zeros(shape, grad.dtype());
  if (grad.numel() == 0) return out;
  const BroadcastRuns layout(shape, grad.shape());
  DispatchFloat(grad.dtype(), "SumToShape", [&](auto zero) {
    using T = decltype(zero);
    if (factor.defined()) {
      SumRuns(Elements<T, true>{grad.data<T>(), factor.data<T>()}, layout, out.data<T>());
    } else {
      SumRuns(Elements<T, false>{grad.data<T>(), nullptr}, layout, out.data<T>());
    }
  });
  return out;
}

}  // namespace

Tensor SumToShape(const Tensor& grad, const Shape& shape) {
  if (grad.shape() == shape) return grad;
  if (grad.dim() == 0) return grad.Reshape(shape);
  return SumElementsToShape(grad, Tensor(), shape);
}

Tensor SumProductToShape(const Tensor& grad, const Tensor& factor, const Shape& shape) {
  if (grad.shape() == shape || factor.shape() != grad.shape() || grad.dim() == 0 ||
      grad.is_expanded() || factor.is_expanded()) {
    return SumToShape(Mul(grad, factor), shape);  // nothing to save, or operands read compactly
  }
  CheckSameDType(grad, factor, "SumToShape");
  return SumElementsToShape(grad, factor, shape);
}

}  // namespace stereo::nn::detail
