// Helpers shared by op implementations: dtype dispatch, argument checks, parallel grains.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn::detail {

// Fixed chunk sizes: results never depend on the thread count (see stereo::ParallelFor).
inline constexpr int kElementwiseGrain = 16384;
inline constexpr int kRowGrain = 1;

// Calls f(T{}) with T = float or double; throws for int64 naming the op.
template <typename F>
void DispatchFloat(DType dtype, const char* op, F&& f) {
  if (dtype == DType::kF32) {
    f(float{});
  } else if (dtype == DType::kF64) {
    f(double{});
  } else {
    throw InvalidArgument(std::string(op) + ": expected a float32 or float64 tensor, got " +
                          DTypeName(dtype));
  }
}

void CheckDefined(const Tensor& t, const char* op, const char* what);
void CheckFloatTensor(const Tensor& t, const char* op, const char* what);
void CheckSameDType(const Tensor& a, const Tensor& b, const char* op);
void CheckDim(const Tensor& t, int dims, const char* op, const char* what);
void CheckSameShape(const Tensor& a, const Tensor& b, const char* op);
// Normalises a possibly negative dim; throws naming the op when out of range.
int NormalizeDim(int dim, int rank, const char* op);

// Range checked cast of an element count to the int range ParallelFor works on.
int ToInt(int64_t n, const char* op);

// (outer, size, inner) split of a shape around dim.
struct DimSplit {
  int64_t outer = 1, size = 1, inner = 1;
};
DimSplit SplitAt(const Shape& shape, int dim);

// Element strides of `shape` when broadcast (right-aligned) to `full`: 0 along the dims where
// `shape` has size 1 or is absent.
void BroadcastStrides(const Shape& shape, const Shape& full, int64_t* strides);

// A tensor of shape `full` (rank >= 1) walked in runs against one operand of shape `part` that
// broadcasts to it: a run is the longest suffix of dims over which the operand is either one
// repeated element (`constant`) or contiguous, so a run is one plain loop and the index
// arithmetic happens once per run. Run r covers full-tensor elements [r * run, (r + 1) * run)
// and starts at operand element Offset(r).
struct BroadcastRuns {
  BroadcastRuns(const Shape& part, const Shape& full);
  int64_t Offset(int64_t r) const;

  Shape full;
  int64_t strides[kMaxDims] = {0, 0, 0, 0, 0};  // BroadcastStrides(part, full)
  int first = 0;                                 // first dim of a run
  int64_t run = 0, runs = 0;
  bool constant = false;
};

// Sums a broadcast gradient down to `shape` (the inverse of broadcasting).
Tensor SumToShape(const Tensor& grad, const Shape& shape);
// SumToShape(Mul(grad, factor), shape), bit for bit, without materialising the product when
// factor has grad's shape (Mul's backward for a broadcast operand: a per-channel scale's gradient).
Tensor SumProductToShape(const Tensor& grad, const Tensor& factor, const Shape& shape);

}  // namespace stereo::nn::detail
