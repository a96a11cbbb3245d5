// Broadcast (stride-0) views: Tensor::Expand and the lazy materialisation behind it.
//
// Why: the backward of a reduction (Sum, Mean) is its incoming gradient repeated along the
// reduced dimensions. Writing that out costs a full-size buffer (100 MB for a 192-disparity sum
// at 256x512) that the next rule (usually Mul, in disparity regression) only reads. A broadcast
// view costs nothing; broadcasting ops read its compact source, and everything else gets the
// full buffer on first access.
#include <algorithm>
#include <cstring>
#include <mutex>

#include "op_util.h"
#include "stereo/nn/autograd.h"
#include "tensor_impl.h"

namespace stereo::nn {
namespace {

std::mutex g_expand_mutex;  // guards `storage`/`expand_source` of broadcast views

// True when `source` (right-aligned) equals `target` or is 1 in every dimension where it differs.
bool BroadcastsTo(const Shape& source, const Shape& target) {
  if (source.size() > target.size()) return false;
  const size_t offset = target.size() - source.size();
  for (size_t i = 0; i < source.size(); ++i) {
    if (source[i] != 1 && source[i] != target[i + offset]) return false;
  }
  return true;
}

// dst (contiguous, `shape`) = src (contiguous, `src_shape`) repeated; elements of `es` bytes.
void BroadcastCopy(const char* src, const Shape& src_shape, char* dst, const Shape& shape, size_t es) {
  if (ShapeNumel(shape) == 0) return;
  if (shape.empty()) {
    std::memcpy(dst, src, es);
    return;
  }
  const detail::BroadcastRuns runs(src_shape, shape);
  const int64_t run = runs.run;
  const int grain = static_cast<int>(std::max<int64_t>(1, detail::kElementwiseGrain / run));
  ParallelFor(0, detail::ToInt(runs.runs, "Expand"), grain, [&](int b, int e) {
    for (int64_t r = b; r < e; ++r) {
      const char* s = src + runs.Offset(r) * es;
      char* o = dst + r * run * es;
      if (!runs.constant) {
        std::memcpy(o, s, static_cast<size_t>(run) * es);
      } else if (es == 4) {
        float v;
        std::memcpy(&v, s, 4);
        std::fill(reinterpret_cast<float*>(o), reinterpret_cast<float*>(o) + run, v);
      } else {
        double v;  // 8-byte elements (float64, int64) copied as bit patterns
        std::memcpy(&v, s, 8);
        std::fill(reinterpret_cast<double*>(o), reinterpret_cast<double*>(o) + run, v);
      }
    }
  });
}

}  // namespace

std::shared_ptr<TensorImpl> ExpandSource(const TensorImpl& impl) {
  if (!impl.expanded.load(std::memory_order_acquire)) return nullptr;
  std::lock_guard<std::mutex> lock(g_expand_mutex);
  return impl.expanded.load(std::memory_order_relaxed) ? impl.expand_source : nullptr;
}

void MaterializeExpanded(TensorImpl* impl) {
  if (!impl->expanded.load(std::memory_order_acquire)) return;
  std::lock_guard<std::mutex> lock(g_expand_mutex);
  if (!impl->expanded.load(std::memory_order_relaxed)) return;  // another thread was first
  const TensorImpl& src = *impl->expand_source;
  const size_t es = DTypeSize(impl->dtype);
  auto storage = std::make_shared<Storage>(static_cast<size_t>(ShapeNumel(impl->shape)) * es);
  BroadcastCopy(static_cast<const char*>(src.storage->data) + src.offset * es, src.shape,
                static_cast<char*>(storage->data), impl->shape, es);
  impl->storage = std::move(storage);
  impl->offset = 0;
  impl->expand_source.reset();
  impl->expanded.store(false, std::memory_order_release);
}

void CopyElementsTo(const TensorImpl& impl, void* dst) {
  const size_t es = DTypeSize(impl.dtype);
  if (std::shared_ptr<TensorImpl> src = ExpandSource(impl)) {
    BroadcastCopy(static_cast<const char*>(src->storage->data) + src->offset * es, src->shape,
                  static_cast<char*>(dst), impl.shape, es);
    return;
  }
  std::memcpy(dst, static_cast<const char*>(impl.storage->data) + impl.offset * es,
              static_cast<size_t>(ShapeNumel(impl.shape)) * es);
}

Tensor Tensor::Expand(const Shape& shape) const {
  if (!defined()) throw InvalidArgument("Expand: undefined tensor");
  if (shape.size() > static_cast<size_t>(kMaxDims) || !BroadcastsTo(this->shape(), shape)) {
    throw InvalidArgument("Expand: cannot broadcast " + ShapeString(this->shape()) + " to " +
                          ShapeString(shape) + " (each dimension must match or be 1)");
  }
  if (shape == this->shape()) return *this;
  auto impl = std::make_shared<TensorImpl>();
  impl->shape = shape;
  impl->dtype = dtype();
  // Broadcasting composes, so a view of a view keeps the original compact source.
  std::shared_ptr<TensorImpl> source = ExpandSource(*impl_);
  impl->expand_source = source ? source : Detach().impl();
  impl->expanded.store(true, std::memory_order_release);
  Tensor out(std::move(impl));
  const Shape original = this->shape();
  RecordOp("Expand", {*this}, &out, [original](const Tensor& g) {
    return std::vector<Tensor>{detail::SumToShape(g, original)};
  });
  return out;
}

bool Tensor::is_expanded() const { return defined() && impl_->expanded.load(std::memory_order_acquire); }

}  // namespace stereo::nn
