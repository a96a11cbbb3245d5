#include "op_util.h"

#include <limits>

namespace stereo::nn::detail {

void CheckDefined(const Tensor& t, const char* op, const char* what) {
  if (!t.defined()) throw InvalidArgument(std::string(op) + ": " + what + " is undefined");
}

void CheckFloatTensor(const Tensor& t, const char* op, const char* what) {
  CheckDefined(t, op, what);
  if (t.dtype() == DType::kI64) {
    throw InvalidArgument(std::string(op) + ": " + what + " must be F32 or F64, got I64 tensor " +
                          ShapeString(t.shape()));
  }
}

void CheckSameDType(const Tensor& a, const Tensor& b, const char* op) {
  if (a.dtype() != b.dtype()) {
    throw InvalidArgument(std::string(op) + ": dtype mismatch, " + DTypeName(a.dtype()) + " " +
                          ShapeString(a.shape()) + " vs " + DTypeName(b.dtype()) + " " +
                          ShapeString(b.shape()));
  }
}

void CheckDim(const Tensor& t, int dims, const char* op, const char* what) {
  CheckDefined(t, op, what);
  if (t.dim() != dims) {
    throw InvalidArgument(std::string(op) + ": " + what + " must be " + std::to_string(dims) +
                          "-D, got shape " + ShapeString(t.shape()));
  }
}

void CheckSameShape(const Tensor& a, const Tensor& b, const char* op) {
  if (a.shape() != b.shape()) {
    throw InvalidArgument(std::string(op) + ": shape mismatch, " + ShapeString(a.shape()) + " vs " +
                          ShapeString(b.shape()));
  }
}

int NormalizeDim(int dim, int rank, const char* op) {
  const int d = dim < 0 ? dim + rank : dim;
  if (d < 0 || d >= rank) {
    throw InvalidArgument(std::string(op) + ": dim " + std::to_string(dim) + " out of range for a " +
                          std::to_string(rank) + "-D tensor");
  }
  return d;
}

int ToInt(int64_t n, const char* op) {
  if (n > std::numeric_limits<int>::max()) {
    throw InvalidArgument(std::string(op) + ": " + std::to_string(n) + " elements exceed the 2^31 limit");
  }
  return static_cast<int>(n);
}

DimSplit SplitAt(const Shape& shape, int dim) {
  DimSplit s;
  for (int i = 0; i < dim; ++i) s.outer *= shape[i];
  s.size = shape[dim];
  for (size_t i = dim + 1; i < shape.size(); ++i) s.inner *= shape[i];
  return s;
}

Tensor SumToShape(const Tensor& grad, const Shape& shape) {
  if (grad.shape() == shape) return grad;
  Tensor out = Tensor::Zeros(shape, grad.dtype());
  const int rank = grad.dim();
  const int offset = rank - static_cast<int>(shape.size());
  // Strides of `out` seen through the broadcast: 0 where the dim was broadcast.
  int64_t strides[kMaxDims] = {0, 0, 0, 0, 0};
  int64_t stride = 1;
  for (int i = static_cast<int>(shape.size()) - 1; i >= 0; --i) {
    strides[i + offset] = shape[i] == 1 ? 0 : stride;
    stride *= shape[i];
  }
  const Shape& gs = grad.shape();
  if (rank == 0) return grad.Reshape(shape);
  // Runs: the longest suffix of dims over which the target is either constant (a reduction into
  // one element) or contiguous (an elementwise add).
  const bool reduce_run = strides[rank - 1] == 0;
  int64_t run = gs[rank - 1];
  int first = rank - 1;
  while (first > 0 && (reduce_run ? strides[first - 1] == 0 : strides[first - 1] == run)) {
    run *= gs[first - 1];
    --first;
  }
  const int64_t runs = run > 0 ? grad.numel() / run : 0;
  DispatchFloat(grad.dtype(), "SumToShape", [&](auto zero) {
    using T = decltype(zero);
    const T* g = grad.data<T>();
    T* o = out.data<T>();
    // Sequential over runs on purpose: a fixed summation order keeps results thread-count
    // independent. A reduced run is summed with 8 interleaved double partial sums.
    for (int64_t r = 0; r < runs; ++r) {
      int64_t rem = r, target = 0;
      for (int d = first - 1; d >= 0; --d) {
        target += (rem % gs[d]) * strides[d];
        rem /= gs[d];
      }
      const T* gr = g + r * run;
      if (reduce_run) {
        double partial[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        int64_t i = 0;
        for (; i + 8 <= run; i += 8) {
          for (int j = 0; j < 8; ++j) partial[j] += static_cast<double>(gr[i + j]);
        }
        double total = 0.0;
        for (; i < run; ++i) total += static_cast<double>(gr[i]);
        for (double p : partial) total += p;
        o[target] = static_cast<T>(static_cast<double>(o[target]) + total);
      } else {
        T* orow = o + target;
        for (int64_t i = 0; i < run; ++i) orow[i] += gr[i];
      }
    }
  });
  return out;
}

}  // namespace stereo::nn::detail
