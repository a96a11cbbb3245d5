// Concat, pad, permute, squeeze/unsqueeze and gather, each with its backward rule.
#include <cstring>

#include "block_copy.h"
#include "op_util.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
using detail::DimSplit;
using detail::DispatchFloat;

Tensor Concat(const std::vector<Tensor>& tensors, int dim) {
  if (tensors.empty()) throw InvalidArgument("Concat: no tensors");
  const Tensor& first = tensors[0];
  detail::CheckFloatTensor(first, "Concat", "tensor 0");
  dim = detail::NormalizeDim(dim, first.dim(), "Concat");
  Shape out_shape = first.shape();
  out_shape[dim] = 0;
  for (size_t t = 0; t < tensors.size(); ++t) {
    const Tensor& x = tensors[t];
    detail::CheckFloatTensor(x, "Concat", "input");
    detail::CheckSameDType(first, x, "Concat");
    bool ok = x.dim() == first.dim();
    for (int d = 0; ok && d < x.dim(); ++d) ok = d == dim || x.shape()[d] == first.shape()[d];
    if (!ok) {
      throw InvalidArgument("Concat: tensor " + std::to_string(t) + " has shape " + ShapeString(x.shape()) +
                            ", incompatible with " + ShapeString(first.shape()) + " along dim " +
                            std::to_string(dim));
    }
    out_shape[dim] += x.shape()[dim];
  }
  Tensor out = Tensor::Empty(out_shape, first.dtype());
  const DimSplit so = detail::SplitAt(out_shape, dim);
  const size_t es = DTypeSize(first.dtype());
  std::vector<int64_t> starts;
  std::vector<detail::CopyRange> copies;
  int64_t start = 0;
  char* dst = static_cast<char*>(out.raw());
  for (const Tensor& x : tensors) {
    const int64_t len = x.shape()[dim];
    const char* src = static_cast<const char*>(x.raw());
    for (int64_t o = 0; o < so.outer; ++o) {
      copies.push_back({dst + (o * so.size + start) * so.inner * es, src + o * len * so.inner * es,
                        static_cast<size_t>(len * so.inner) * es});
    }
    starts.push_back(start);
    start += len;
  }
  detail::CopyRanges(copies);
  std::vector<int64_t> lengths;
  for (const Tensor& x : tensors) lengths.push_back(x.shape()[dim]);
  RecordOp("Concat", tensors, &out, [dim, starts, lengths](const Tensor& g) {
    std::vector<Tensor> grads;
    for (size_t t = 0; t < starts.size(); ++t) {
      // Narrow copies (or views when contiguous); under NoGradGuard nothing is recorded.
      grads.push_back(g.Narrow(dim, starts[t], lengths[t]));
    }
    return grads;
  });
  return out;
}

namespace {
// Copies `src` (shape s_shape) into `dst` (shape d_shape) at per-dim offset `lo` (may be
// negative = crop), elements outside either are skipped.
template <typename T>
void CopyBox(const T* src, const Shape& s_shape, T* dst, const Shape& d_shape, const std::vector<int64_t>& lo) {
  const int rank = static_cast<int>(s_shape.size());
  const int64_t n = ShapeNumel(s_shape);
  if (n == 0) return;
  int64_t index[kMaxDims] = {0, 0, 0, 0, 0};
  for (int64_t i = 0; i < n; ++i) {
    bool inside = true;
    int64_t target = 0;
    for (int d = 0; d < rank; ++d) {
      const int64_t p = index[d] + lo[d];
      if (p < 0 || p >= d_shape[d]) {
        inside = false;
        break;
      }
      target = target * d_shape[d] + p;
    }
    if (inside) dst[target] = src[i];
    for (int d = rank - 1; d >= 0; --d) {
      if (++index[d] < s_shape[d]) break;
      index[d] = 0;
    }
  }
}
}  // namespace

Tensor Pad(const Tensor& a, const std::vector<int64_t>& padding, double value) {
  detail::CheckFloatTensor(a, "Pad", "input");
  if (padding.size() % 2 != 0 || padding.size() > 2 * static_cast<size_t>(a.dim())) {
    throw InvalidArgument("Pad: expected an even number of paddings, at most " + std::to_string(2 * a.dim()) +
                          " for shape " + ShapeString(a.shape()) + ", got " + std::to_string(padding.size()));
  }
  Shape out_shape = a.shape();
  std::vector<int64_t> lo(a.dim(), 0);
  for (size_t i = 0; i < padding.size() / 2; ++i) {
    const int d = a.dim() - 1 - static_cast<int>(i);
    if (padding[2 * i] < 0 || padding[2 * i + 1] < 0) {
      throw InvalidArgument("Pad: negative padding for dim " + std::to_string(d));
    }
    lo[d] = padding[2 * i];
    out_shape[d] += padding[2 * i] + padding[2 * i + 1];
  }
  Tensor out = Tensor::Full(out_shape, value, a.dtype());
  DispatchFloat(a.dtype(), "Pad", [&](auto zero) {
    using T = decltype(zero);
    CopyBox(a.data<T>(), a.shape(), out.data<T>(), out_shape, lo);
  });
  const Shape shape = a.shape();
  RecordOp("Pad", {a}, &out, [shape, lo](const Tensor& g) {
    Tensor gx = Tensor::Empty(shape, g.dtype());
    std::vector<int64_t> neg(lo.size());
    for (size_t i = 0; i < lo.size(); ++i) neg[i] = -lo[i];
    DispatchFloat(g.dtype(), "Pad", [&](auto zero) {
      using T = decltype(zero);
      CopyBox(g.data<T>(), g.shape(), gx.data<T>(), shape, neg);
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

namespace {
template <typename T>
void PermuteKernel(const T* src, const Shape& s_shape, const std::vector<int>& perm, T* dst) {
  const int rank = static_cast<int>(s_shape.size());
  int64_t s_strides[kMaxDims];
  int64_t stride = 1;
  for (int d = rank - 1; d >= 0; --d) {
    s_strides[d] = stride;
    stride *= s_shape[d];
  }
  Shape o_shape(rank);
  int64_t walk[kMaxDims];
  for (int d = 0; d < rank; ++d) {
    o_shape[d] = s_shape[perm[d]];
    walk[d] = s_strides[perm[d]];
  }
  const int64_t n = ShapeNumel(s_shape);
  int64_t index[kMaxDims] = {0, 0, 0, 0, 0};
  int64_t source = 0;
  for (int64_t i = 0; i < n; ++i) {
    dst[i] = src[source];
    for (int d = rank - 1; d >= 0; --d) {
      if (++index[d] < o_shape[d]) {
        source += walk[d];
        break;
      }
      source -= walk[d] * (o_shape[d] - 1);
      index[d] = 0;
    }
  }
}
}  // namespace

Tensor Permute(const Tensor& a, const std::vector<int>& perm) {
  detail::CheckFloatTensor(a, "Permute", "input");
  std::vector<bool> seen(a.dim(), false);
  bool ok = static_cast<int>(perm.size()) == a.dim();
  for (size_t i = 0; ok && i < perm.size(); ++i) {
    ok = perm[i] >= 0 && perm[i] < a.dim() && !seen[perm[i]];
    if (ok) seen[perm[i]] = true;
  }
  if (!ok) throw InvalidArgument("Permute: not a permutation of the dims of " + ShapeString(a.shape()));
  Shape out_shape(a.dim());
  for (int d = 0; d < a.dim(); ++d) out_shape[d] = a.shape()[perm[d]];
  Tensor out = Tensor::Empty(out_shape, a.dtype());
  DispatchFloat(a.dtype(), "Permute", [&](auto zero) {
    using T = decltype(zero);
    PermuteKernel(a.data<T>(), a.shape(), perm, out.data<T>());
  });
  std::vector<int> inverse(perm.size());
  for (size_t i = 0; i < perm.size(); ++i) inverse[perm[i]] = static_cast<int>(i);
  RecordOp("Permute", {a}, &out, [inverse](const Tensor& g) {
    return std::vector<Tensor>{Permute(g, inverse)};
  });
  return out;
}

Tensor Unsqueeze(const Tensor& a, int dim) {
  detail::CheckDefined(a, "Unsqueeze", "input");
  dim = detail::NormalizeDim(dim, a.dim() + 1, "Unsqueeze");
  Shape s = a.shape();
  s.insert(s.begin() + dim, 1);
  return a.Reshape(s);
}

Tensor Squeeze(const Tensor& a, int dim) {
  detail::CheckDefined(a, "Squeeze", "input");
  dim = detail::NormalizeDim(dim, a.dim(), "Squeeze");
  if (a.shape()[dim] != 1) {
    throw InvalidArgument("Squeeze: dim " + std::to_string(dim) + " of " + ShapeString(a.shape()) +
                          " is not of size 1");
  }
  Shape s = a.shape();
  s.erase(s.begin() + dim);
  return a.Reshape(s);
}

Tensor Gather(const Tensor& a, int dim, const Tensor& index) {
  detail::CheckFloatTensor(a, "Gather", "input");
  detail::CheckDefined(index, "Gather", "index");
  if (index.dtype() != DType::kI64) {
    throw InvalidArgument(std::string("Gather: index must be I64, got ") + DTypeName(index.dtype()));
  }
  dim = detail::NormalizeDim(dim, a.dim(), "Gather");
  bool ok = index.dim() == a.dim();
  for (int d = 0; ok && d < a.dim(); ++d) ok = d == dim || index.shape()[d] <= a.shape()[d];
  if (!ok) {
    throw InvalidArgument("Gather: index shape " + ShapeString(index.shape()) + " incompatible with input " +
                          ShapeString(a.shape()) + " along dim " + std::to_string(dim));
  }
  const int rank = a.dim();
  const Shape& is = index.shape();
  const Shape as = a.shape();
  int64_t a_strides[kMaxDims];
  int64_t stride = 1;
  for (int d = rank - 1; d >= 0; --d) {
    a_strides[d] = stride;
    stride *= as[d];
  }
  // Flat source position of every output element (validated once, reused by backward).
  std::vector<int64_t> source(static_cast<size_t>(index.numel()));
  const int64_t* idx = index.data<int64_t>();
  int64_t pos[kMaxDims] = {0, 0, 0, 0, 0};
  for (int64_t i = 0; i < index.numel(); ++i) {
    const int64_t k = idx[i];
    if (k < 0 || k >= as[dim]) {
      throw InvalidArgument("Gather: index value " + std::to_string(k) + " outside [0, " +
                            std::to_string(as[dim]) + ") for dim " + std::to_string(dim));
    }
    int64_t s = 0;
    for (int d = 0; d < rank; ++d) s += (d == dim ? k : pos[d]) * a_strides[d];
    source[i] = s;
    for (int d = rank - 1; d >= 0; --d) {
      if (++pos[d] < is[d]) break;
      pos[d] = 0;
    }
  }
  Tensor out = Tensor::Empty(is, a.dtype());
  DispatchFloat(a.dtype(), "Gather", [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    T* o = out.data<T>();
    for (size_t i = 0; i < source.size(); ++i) o[i] = x[source[i]];
  });
  RecordOp("Gather", {a}, &out, [as, source](const Tensor& g) {
    Tensor gx = Tensor::Zeros(as, g.dtype());
    DispatchFloat(g.dtype(), "Gather", [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      T* o = gx.data<T>();
      for (size_t i = 0; i < source.size(); ++i) o[source[i]] += pg[i];
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace stereo::nn
