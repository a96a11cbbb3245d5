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

void BroadcastStrides(const Shape& shape, const Shape& full, int64_t* strides) {
  const int offset = static_cast<int>(full.size() - shape.size());
  int64_t stride = 1;
  for (int i = static_cast<int>(full.size()) - 1; i >= 0; --i) {
    const int j = i - offset;
    if (j < 0) {
      strides[i] = 0;
      continue;
    }
    strides[i] = shape[j] == 1 ? 0 : stride;
    stride *= shape[j];
  }
}

BroadcastRuns::BroadcastRuns(const Shape& part, const Shape& full_shape) : full(full_shape) {
  const int rank = static_cast<int>(full.size());
  BroadcastStrides(part, full, strides);
  constant = strides[rank - 1] == 0;
  run = full[rank - 1];
  first = rank - 1;
  while (first > 0 && (constant ? strides[first - 1] == 0 : strides[first - 1] == run)) {
    run *= full[first - 1];
    --first;
  }
  runs = run > 0 ? ShapeNumel(full) / run : 0;
}

int64_t BroadcastRuns::Offset(int64_t r) const {
  int64_t offset = 0;
  for (int d = first - 1; d >= 0; --d) {
    offset += (r % full[d]) * strides[d];
    r /= full[d];
  }
  return offset;
}

}  // namespace stereo::nn::detail
