// stereo::nn — a small from-scratch CNN engine (tensors, reverse-mode autograd, ops, modules).
//
// A Tensor is a cheap handle (shared_ptr) to a contiguous row-major buffer of float32, float64
// (for gradient checks) or int64 (indices, num_batches_tracked), with up to 5 dimensions
// (N C D H W). Copying a Tensor copies the handle, not the data. Views (Reshape, Narrow along the
// outermost non-trivial dimension, Detach) share storage; Expand makes a broadcast view with no
// buffer of its own (materialised on first raw access). Everything else allocates from the
// toolkit's one recycling allocator (stereo/base/buffer_allocator.h, shared with cost volumes), so
// a forward/backward pass does not hit malloc per op after the first iteration, and an open
// ScopedMemoryBudget bounds the activations (ResourceError naming needed and allowed bytes).
//
// Autograd in five lines:
//   Tensor w = Tensor::Randn({3, 4}, &rng).set_requires_grad(true);
//   Tensor loss = Sum(Mul(w, w));        // ops in ops.h record a dynamic tape
//   loss.Backward();                     // reverse sweep from a scalar
//   w.grad();                            // d loss / d w, same shape as w
//   { NoGradGuard guard; ... }           // inference: no tape, intermediates die immediately
//
// Errors: shape or dtype mismatches throw stereo::InvalidArgument naming the op and the shapes.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace stereo::nn {

enum class DType { kF32, kF64, kI64 };
const char* DTypeName(DType dtype);  // "F32", "F64", "I64" (safetensors spelling)
size_t DTypeSize(DType dtype);

using Shape = std::vector<int64_t>;
std::string ShapeString(const Shape& shape);  // "[1, 3, 5]"
int64_t ShapeNumel(const Shape& shape);

inline constexpr int kMaxDims = 5;

// Deterministic random numbers, identical on every platform (no std:: distributions).
class Rng {
 public:
  explicit Rng(uint64_t seed = 42);
  uint64_t NextU64();
  double Uniform();                    // [0, 1)
  double Uniform(double lo, double hi);
  double Normal();                     // standard normal (Box-Muller)
 private:
  uint64_t state_;
};

struct TensorImpl;  // private (nets/src/tensor_impl.h)

class Tensor {
 public:
  Tensor() = default;  // undefined tensor (e.g. an absent bias); defined() is false

  // --- Creation (contiguous, from the recycling allocator) ----------------------------------
  static Tensor Empty(const Shape& shape, DType dtype = DType::kF32);  // uninitialised
  static Tensor Zeros(const Shape& shape, DType dtype = DType::kF32);
  static Tensor Ones(const Shape& shape, DType dtype = DType::kF32);
  static Tensor Full(const Shape& shape, double value, DType dtype = DType::kF32);
  static Tensor Scalar(double value, DType dtype = DType::kF32);  // shape []
  static Tensor FromVector(const std::vector<float>& values, const Shape& shape);
  static Tensor FromVector(const std::vector<double>& values, const Shape& shape);
  static Tensor FromVector(const std::vector<int64_t>& values, const Shape& shape);
  static Tensor Randn(const Shape& shape, Rng* rng, DType dtype = DType::kF32);
  static Tensor Rand(const Shape& shape, double lo, double hi, Rng* rng, DType dtype = DType::kF32);
  // 0, 1, ..., n-1 as a 1-D tensor.
  static Tensor Arange(int64_t n, DType dtype = DType::kF32);

  // --- Metadata -----------------------------------------------------------------------------
  bool defined() const { return impl_ != nullptr; }
  const Shape& shape() const;
  int dim() const;
  int64_t size(int d) const;  // negative d counts from the end
  int64_t numel() const;
  DType dtype() const;
  size_t nbytes() const { return static_cast<size_t>(numel()) * DTypeSize(dtype()); }

  // --- Data ---------------------------------------------------------------------------------
  // Typed pointer to the first element; throws InvalidArgument if T does not match dtype().
  template <typename T>
  T* data();
  template <typename T>
  const T* data() const;
  const void* raw() const;
  void* raw();
  // The value of a one-element tensor (any dtype), as double.
  double item() const;
  // Element at a flat index, as double (slow; for tests and small reads).
  double Get(int64_t flat_index) const;
  std::vector<double> ToDoubleVector() const;
  // Identity of the underlying buffer: equal for views of the same storage.
  const void* storage_id() const;
  // True when this handle is the only one on its tensor and buffer (no copy of the handle, no
  // view, no broadcast source, no autograd history or grad): an op that was handed the tensor as
  // an rvalue may then write its output over it (NoGrad inference, see Relu(Tensor&&)).
  bool IsSoleOwner() const;

  // --- Autograd -----------------------------------------------------------------------------
  bool requires_grad() const;
  // Marks a leaf as a trainable input; throws InvalidArgument on a non-leaf or an int64 tensor.
  Tensor& set_requires_grad(bool value);
  bool is_leaf() const;  // not produced by a recorded op
  // Accumulated gradient of a leaf (undefined until a Backward reached it).
  Tensor grad() const;
  void set_grad(const Tensor& grad);
  void ZeroGrad();  // drops the gradient buffer
  // Reverse sweep from this one-element tensor. Throws InvalidArgument if it does not require
  // grad or has more than one element, and when the graph was already consumed by a Backward.
  void Backward() const;

  // --- Views and copies ---------------------------------------------------------------------
  // Same storage, no autograd history.
  Tensor Detach() const;
  // Deep copy (differentiable).
  Tensor Clone() const;
  // F32 <-> F64 conversion (differentiable); a no-op handle copy when already of that dtype.
  Tensor To(DType dtype) const;
  // Same storage, new shape with the same numel; one entry may be -1 (inferred). Differentiable.
  Tensor Reshape(const Shape& shape) const;
  // Elements [start, start + length) along dim. Shares storage when every dimension before dim
  // has size 1 (the slice is then contiguous); otherwise copies. Differentiable.
  Tensor Narrow(int dim, int64_t start, int64_t length) const;
  // Broadcast view: `shape` must have at least this tensor's rank and match it (right-aligned)
  // wherever this tensor's size is not 1; those dims are repeated without copying (PyTorch's
  // expand). Differentiable. Broadcasting ops (Add, Sub, Mul, Div) read the compact source;
  // every other access (data(), raw(), a Reshape/Narrow view) first materialises the full
  // buffer once, so a broadcast view behaves exactly like a plain tensor. Like PyTorch's expand
  // it aliases this tensor's storage until it is materialised.
  Tensor Expand(const Shape& shape) const;
  // True for a broadcast view that has not been materialised yet (no buffer of its own).
  bool is_expanded() const;
  // In-place copy of values from a tensor of the same shape (and any float dtype); no autograd.
  void CopyFrom(const Tensor& source);
  // In-place fill; no autograd.
  void Fill(double value);

  // Internal handle access for ops (nets/src). Not part of the stable API.
  const std::shared_ptr<TensorImpl>& impl() const { return impl_; }
  explicit Tensor(std::shared_ptr<TensorImpl> impl) : impl_(std::move(impl)) {}

 private:
  std::shared_ptr<TensorImpl> impl_;
};

}  // namespace stereo::nn
