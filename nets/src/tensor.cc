#include "stereo/nn/tensor.h"

#include <cmath>
#include <cstring>
#include <new>

#include "block_copy.h"
#include "op_util.h"
#include "stereo/base/buffer_allocator.h"
#include "stereo/nn/autograd.h"
#include "tensor_impl.h"

namespace stereo::nn {

// Inference passes (no autograd tape) may trim the cache to the live peak; a training step
// repeats its allocation sequence every iteration and must keep hitting the cache instead.
Storage::Storage(size_t size) : bytes(size) {
  data = AcquireBuffer(size, &capacity, !GradEnabled());
  if (data == nullptr) throw std::bad_alloc();
}
Storage::~Storage() { ReleaseBuffer(data, capacity); }

const char* DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32: return "F32";
    case DType::kF64: return "F64";
    case DType::kI64: return "I64";
  }
  return "?";
}

size_t DTypeSize(DType dtype) { return dtype == DType::kF32 ? 4 : 8; }

std::string ShapeString(const Shape& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

int64_t ShapeNumel(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

// --- Rng (splitmix64: tiny, platform independent) ----------------------------------------------
Rng::Rng(uint64_t seed) : state_(seed) {}

uint64_t Rng::NextU64() {
  uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double Rng::Uniform() { return static_cast<double>(NextU64() >> 11) * (1.0 / 9007199254740992.0); }
double Rng::Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
double Rng::Normal() {
  double u1 = Uniform();
  while (u1 <= 0.0) u1 = Uniform();
  const double u2 = Uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// --- Creation ---------------------------------------------------------------------------------
Tensor Tensor::Empty(const Shape& shape, DType dtype) {
  if (shape.size() > static_cast<size_t>(kMaxDims)) {
    throw InvalidArgument("Tensor: at most " + std::to_string(kMaxDims) + " dimensions, got " +
                          ShapeString(shape));
  }
  for (int64_t d : shape) {
    if (d < 0) throw InvalidArgument("Tensor: negative size in shape " + ShapeString(shape));
  }
  auto impl = std::make_shared<TensorImpl>();
  impl->shape = shape;
  impl->dtype = dtype;
  impl->storage = std::make_shared<Storage>(static_cast<size_t>(ShapeNumel(shape)) * DTypeSize(dtype));
  return Tensor(std::move(impl));
}

Tensor Tensor::Zeros(const Shape& shape, DType dtype) {
  Tensor t = Empty(shape, dtype);
  std::memset(t.raw(), 0, t.nbytes());
  return t;
}

Tensor Tensor::Ones(const Shape& shape, DType dtype) { return Full(shape, 1.0, dtype); }

Tensor Tensor::Full(const Shape& shape, double value, DType dtype) {
  Tensor t = Empty(shape, dtype);
  t.Fill(value);
  return t;
}

Tensor Tensor::Scalar(double value, DType dtype) { return Full({}, value, dtype); }

namespace {
template <typename T>
Tensor FromValues(const std::vector<T>& values, const Shape& shape, DType dtype) {
  if (static_cast<int64_t>(values.size()) != ShapeNumel(shape)) {
    throw InvalidArgument("Tensor::FromVector: " + std::to_string(values.size()) +
                          " values do not fill shape " + ShapeString(shape));
  }
  Tensor t = Tensor::Empty(shape, dtype);
  if (!values.empty()) std::memcpy(t.raw(), values.data(), values.size() * sizeof(T));
  return t;
}
}  // namespace

Tensor Tensor::FromVector(const std::vector<float>& v, const Shape& s) { return FromValues(v, s, DType::kF32); }
Tensor Tensor::FromVector(const std::vector<double>& v, const Shape& s) { return FromValues(v, s, DType::kF64); }
Tensor Tensor::FromVector(const std::vector<int64_t>& v, const Shape& s) { return FromValues(v, s, DType::kI64); }

Tensor Tensor::Randn(const Shape& shape, Rng* rng, DType dtype) {
  Tensor t = Empty(shape, dtype);
  detail::DispatchFloat(dtype, "Randn", [&](auto zero) {
    using T = decltype(zero);
    T* p = t.data<T>();
    for (int64_t i = 0; i < t.numel(); ++i) p[i] = static_cast<T>(rng->Normal());
  });
  return t;
}

Tensor Tensor::Rand(const Shape& shape, double lo, double hi, Rng* rng, DType dtype) {
  Tensor t = Empty(shape, dtype);
  detail::DispatchFloat(dtype, "Rand", [&](auto zero) {
    using T = decltype(zero);
    T* p = t.data<T>();
    for (int64_t i = 0; i < t.numel(); ++i) p[i] = static_cast<T>(rng->Uniform(lo, hi));
  });
  return t;
}

Tensor Tensor::Arange(int64_t n, DType dtype) {
  Tensor t = Empty({n}, dtype);
  for (int64_t i = 0; i < n; ++i) {
    if (dtype == DType::kF32) t.data<float>()[i] = static_cast<float>(i);
    else if (dtype == DType::kF64) t.data<double>()[i] = static_cast<double>(i);
    else t.data<int64_t>()[i] = i;
  }
  return t;
}

// --- Metadata and data ------------------------------------------------------------------------
namespace {
const TensorImpl& Checked(const std::shared_ptr<TensorImpl>& impl) {
  if (!impl) throw InvalidArgument("Tensor: operation on an undefined tensor");
  return *impl;
}
template <typename T>
DType DTypeOf();
template <> DType DTypeOf<float>() { return DType::kF32; }
template <> DType DTypeOf<double>() { return DType::kF64; }
template <> DType DTypeOf<int64_t>() { return DType::kI64; }
}  // namespace

const Shape& Tensor::shape() const { return Checked(impl_).shape; }
int Tensor::dim() const { return static_cast<int>(shape().size()); }
int64_t Tensor::size(int d) const { return shape()[detail::NormalizeDim(d, dim(), "Tensor::size")]; }
int64_t Tensor::numel() const { return ShapeNumel(shape()); }
DType Tensor::dtype() const { return Checked(impl_).dtype; }

const void* Tensor::raw() const {
  const TensorImpl& impl = Checked(impl_);
  MaterializeExpanded(impl_.get());  // a broadcast view gets its full buffer on first access
  return static_cast<const char*>(impl.storage->data) + impl.offset * DTypeSize(impl.dtype);
}
void* Tensor::raw() { return const_cast<void*>(static_cast<const Tensor*>(this)->raw()); }

template <typename T>
T* Tensor::data() {
  if (dtype() != DTypeOf<T>()) {
    throw InvalidArgument(std::string("Tensor::data: tensor holds ") + DTypeName(dtype()) +
                          ", accessed as " + DTypeName(DTypeOf<T>()));
  }
  return static_cast<T*>(raw());
}
template <typename T>
const T* Tensor::data() const {
  return const_cast<Tensor*>(this)->data<T>();
}
template float* Tensor::data<float>();
template double* Tensor::data<double>();
template int64_t* Tensor::data<int64_t>();
template const float* Tensor::data<float>() const;
template const double* Tensor::data<double>() const;
template const int64_t* Tensor::data<int64_t>() const;

double Tensor::Get(int64_t i) const {
  if (i < 0 || i >= numel()) {
    throw InvalidArgument("Tensor::Get: index " + std::to_string(i) + " outside " + ShapeString(shape()));
  }
  switch (dtype()) {
    case DType::kF32: return data<float>()[i];
    case DType::kF64: return data<double>()[i];
    case DType::kI64: return static_cast<double>(data<int64_t>()[i]);
  }
  return 0.0;
}

double Tensor::item() const {
  if (numel() != 1) {
    throw InvalidArgument("Tensor::item: expected one element, shape is " + ShapeString(shape()));
  }
  return Get(0);
}

std::vector<double> Tensor::ToDoubleVector() const {
  std::vector<double> v(static_cast<size_t>(numel()));
  for (int64_t i = 0; i < numel(); ++i) v[i] = Get(i);
  return v;
}

bool Tensor::IsSoleOwner() const {
  return impl_ != nullptr && impl_.use_count() == 1 && !impl_->expanded.load() && impl_->storage != nullptr &&
         impl_->storage.use_count() == 1 && impl_->offset == 0 && impl_->grad_fn == nullptr && !impl_->requires_grad &&
         impl_->grad == nullptr &&
         impl_->storage->bytes == static_cast<size_t>(numel()) * DTypeSize(impl_->dtype);
}

const void* Tensor::storage_id() const {
  Checked(impl_);
  MaterializeExpanded(impl_.get());
  return impl_->storage.get();
}

void Tensor::Fill(double value) {
  const int64_t n = numel();
  switch (dtype()) {
    case DType::kF32: { float* p = data<float>(); for (int64_t i = 0; i < n; ++i) p[i] = static_cast<float>(value); break; }
    case DType::kF64: { double* p = data<double>(); for (int64_t i = 0; i < n; ++i) p[i] = value; break; }
    case DType::kI64: { int64_t* p = data<int64_t>(); for (int64_t i = 0; i < n; ++i) p[i] = static_cast<int64_t>(value); break; }
  }
}

void Tensor::CopyFrom(const Tensor& source) {
  if (source.shape() != shape()) {
    throw InvalidArgument("Tensor::CopyFrom: source shape " + ShapeString(source.shape()) +
                          " differs from " + ShapeString(shape()));
  }
  if (source.dtype() == dtype()) {
    if (source.is_expanded()) {
      CopyElementsTo(*source.impl(), raw());  // reads a broadcast view without materialising it
    } else {
      std::memmove(raw(), source.raw(), nbytes());  // memmove: source may alias this tensor
    }
    return;
  }
  for (int64_t i = 0; i < numel(); ++i) {
    const double v = source.Get(i);
    if (dtype() == DType::kF32) data<float>()[i] = static_cast<float>(v);
    else if (dtype() == DType::kF64) data<double>()[i] = v;
    else data<int64_t>()[i] = static_cast<int64_t>(v);
  }
}

// --- Autograd accessors -----------------------------------------------------------------------
bool Tensor::requires_grad() const { return Checked(impl_).requires_grad; }
bool Tensor::is_leaf() const { return Checked(impl_).grad_fn == nullptr; }

Tensor& Tensor::set_requires_grad(bool value) {
  if (!is_leaf()) throw InvalidArgument("set_requires_grad: only leaf tensors can be marked");
  if (value && dtype() == DType::kI64) {
    throw InvalidArgument("set_requires_grad: an I64 tensor cannot require grad");
  }
  impl_->requires_grad = value;
  return *this;
}

Tensor Tensor::grad() const { return Tensor(Checked(impl_).grad); }

void Tensor::set_grad(const Tensor& grad) {
  if (grad.defined() && (grad.shape() != shape() || grad.dtype() != dtype())) {
    throw InvalidArgument("set_grad: gradient " + ShapeString(grad.shape()) + " " + DTypeName(grad.dtype()) +
                          " does not match tensor " + ShapeString(shape()) + " " + DTypeName(dtype()));
  }
  Checked(impl_);
  impl_->grad = grad.impl();
}

void Tensor::ZeroGrad() {
  Checked(impl_);
  impl_->grad.reset();
}

// --- Views and copies -------------------------------------------------------------------------
Tensor Tensor::Detach() const {
  const TensorImpl& src = Checked(impl_);
  auto impl = std::make_shared<TensorImpl>();
  impl->shape = src.shape;
  impl->dtype = src.dtype;
  if (std::shared_ptr<TensorImpl> source = ExpandSource(src)) {  // stays a broadcast view
    impl->expand_source = std::move(source);
    impl->expanded.store(true, std::memory_order_release);
    return Tensor(std::move(impl));
  }
  impl->storage = src.storage;
  impl->offset = src.offset;
  return Tensor(std::move(impl));
}

Tensor Tensor::Clone() const {
  Tensor out = Empty(shape(), dtype());
  CopyElementsTo(*impl_, out.raw());
  RecordOp("Clone", {*this}, &out, [](const Tensor& g) { return std::vector<Tensor>{g}; });
  return out;
}

Tensor Tensor::To(DType target) const {
  if (target == dtype()) return *this;
  if (dtype() == DType::kI64 || target == DType::kI64) {
    Tensor out = Empty(shape(), target);
    out.CopyFrom(*this);
    return out;  // integer casts are not differentiable
  }
  Tensor out = Empty(shape(), target);
  out.CopyFrom(*this);
  const DType source = dtype();
  RecordOp("To", {*this}, &out, [source](const Tensor& g) { return std::vector<Tensor>{g.To(source)}; });
  return out;
}

Tensor Tensor::Reshape(const Shape& new_shape) const {
  Shape resolved = new_shape;
  int infer = -1;
  int64_t known = 1;
  for (size_t i = 0; i < resolved.size(); ++i) {
    if (resolved[i] == -1) {
      if (infer >= 0) throw InvalidArgument("Reshape: more than one -1 in " + ShapeString(new_shape));
      infer = static_cast<int>(i);
    } else {
      known *= resolved[i];
    }
  }
  if (infer >= 0 && known > 0) resolved[infer] = numel() / known;
  if (ShapeNumel(resolved) != numel() || resolved.size() > static_cast<size_t>(kMaxDims)) {
    throw InvalidArgument("Reshape: cannot view " + ShapeString(shape()) + " as " + ShapeString(new_shape));
  }
  MaterializeExpanded(impl_.get());  // a view needs a buffer to share
  Tensor out = Detach();
  out.impl()->shape = resolved;
  const Shape original = shape();
  RecordOp("Reshape", {*this}, &out, [original](const Tensor& g) {
    return std::vector<Tensor>{g.Reshape(original)};
  });
  return out;
}

Tensor Tensor::Narrow(int d, int64_t start, int64_t length) const {
  d = detail::NormalizeDim(d, dim(), "Narrow");
  const int64_t extent = shape()[d];
  if (start < 0 || length < 0 || start + length > extent) {
    throw InvalidArgument("Narrow: range [" + std::to_string(start) + ", " + std::to_string(start + length) +
                          ") outside dim " + std::to_string(d) + " of " + ShapeString(shape()));
  }
  const detail::DimSplit split = detail::SplitAt(shape(), d);
  Shape out_shape = shape();
  out_shape[d] = length;
  Tensor out;
  if (split.outer == 1) {
    MaterializeExpanded(impl_.get());
    out = Detach();
    out.impl()->shape = out_shape;
    out.impl()->offset += start * split.inner;
  } else {
    out = Empty(out_shape, dtype());
    const size_t es = DTypeSize(dtype());
    const char* src = static_cast<const char*>(raw());
    char* dst = static_cast<char*>(out.raw());
    std::vector<detail::CopyRange> copies;
    for (int64_t o = 0; o < split.outer; ++o) {
      copies.push_back({dst + o * length * split.inner * es, src + (o * extent + start) * split.inner * es,
                        static_cast<size_t>(length * split.inner) * es});
    }
    detail::CopyRanges(copies);
  }
  const Shape original = shape();
  RecordOp("Narrow", {*this}, &out, [original, d, start, length, split](const Tensor& g) {
    Tensor gx = Tensor::Zeros(original, g.dtype());
    const size_t es = DTypeSize(g.dtype());
    const char* src = static_cast<const char*>(g.raw());
    char* dst = static_cast<char*>(gx.raw());
    std::vector<detail::CopyRange> copies;
    for (int64_t o = 0; o < split.outer; ++o) {
      copies.push_back({dst + (o * split.size + start) * split.inner * es, src + o * length * split.inner * es,
                        static_cast<size_t>(length * split.inner) * es});
    }
    detail::CopyRanges(copies);
    (void)d;
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace stereo::nn
