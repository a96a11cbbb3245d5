// Reductions and softmax, each with its backward rule. Sums accumulate in double in a fixed
// order (fixed chunks, combined sequentially), so results do not depend on the thread count.
#include <algorithm>
#include <cmath>
#include <limits>

#include "op_util.h"
#include "simd_math.h"
#include "streaming_store.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;
using detail::DimSplit;

// The gradient of a sum along `dim`: g (that dim removed or kept as 1), times scale, repeated
// along dim as a broadcast view (no full-size buffer; see Tensor::Expand).
Tensor ExpandAlong(const Tensor& g, const Shape& shape, int dim, double scale) {
  Shape kept = shape;
  kept[dim] = 1;
  const Tensor small = g.Reshape(kept);
  return (scale == 1.0 ? small : MulScalar(small, scale)).Expand(shape);
}

Tensor SumAll(const Tensor& a, double scale, const char* name) {
  detail::CheckFloatTensor(a, name, "input");
  Tensor out = Tensor::Empty({}, a.dtype());
  const int n = detail::ToInt(a.numel(), name);
  constexpr int kGrain = 65536;
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    std::vector<double> partial((n + kGrain - 1) / kGrain + 1, 0.0);
    ParallelFor(0, n, kGrain, [&](int b, int e) {
      // 8 interleaved partial sums (a fixed order) instead of one long dependency chain.
      double lanes[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      int i = b;
      for (; i + 8 <= e; i += 8) {
        for (int j = 0; j < 8; ++j) lanes[j] += static_cast<double>(x[i + j]);
      }
      double s = 0.0;
      for (; i < e; ++i) s += x[i];
      for (double v : lanes) s += v;
      partial[b / kGrain] = s;
    });
    double total = 0.0;
    for (double p : partial) total += p;
    out.data<T>()[0] = static_cast<T>(total * scale);
  });
  const Shape shape = a.shape();
  RecordOp(name, {a}, &out, [shape, scale](const Tensor& g) {
    return std::vector<Tensor>{Tensor::Scalar(g.item() * scale, g.dtype()).Expand(shape)};
  });
  return out;
}

Tensor SumDim(const Tensor& a, int dim, bool keep_dim, bool mean, const char* name) {
  detail::CheckFloatTensor(a, name, "input");
  dim = detail::NormalizeDim(dim, a.dim(), name);
  const DimSplit s = detail::SplitAt(a.shape(), dim);
  Shape out_shape = a.shape();
  if (keep_dim) out_shape[dim] = 1;
  else out_shape.erase(out_shape.begin() + dim);
  const double scale = mean ? 1.0 / static_cast<double>(s.size) : 1.0;
  Tensor out = Tensor::Empty(out_shape, a.dtype());
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    T* o = out.data<T>();
    if (s.inner == 1) {
      ParallelFor(0, detail::ToInt(s.outer, name), 256, [&](int b, int e) {
        for (int64_t i = b; i < e; ++i) {
          double acc = 0.0;
          for (int64_t k = 0; k < s.size; ++k) acc += x[i * s.size + k];
          o[i] = static_cast<T>(acc * scale);
        }
      });
      return;
    }
    // Blocks of contiguous output columns: each column still sums its k values in order (so the
    // result is that of the per-column loop), but the rows are read contiguously.
    constexpr int64_t kBlock = 256;
    const int64_t blocks = (s.inner + kBlock - 1) / kBlock;
    ParallelFor(0, detail::ToInt(s.outer * blocks, name), 1, [&](int b, int e) {
      double acc[kBlock];
      for (int job = b; job < e; ++job) {
        const int64_t i = job / blocks, j0 = (job % blocks) * kBlock;
        const int64_t n = std::min(kBlock, s.inner - j0);
        for (int64_t j = 0; j < n; ++j) acc[j] = 0.0;
        for (int64_t k = 0; k < s.size; ++k) {
          const T* row = x + (i * s.size + k) * s.inner + j0;
          for (int64_t j = 0; j < n; ++j) acc[j] += static_cast<double>(row[j]);
        }
        T* orow = o + i * s.inner + j0;
        for (int64_t j = 0; j < n; ++j) orow[j] = static_cast<T>(acc[j] * scale);
      }
    });
  });
  const Shape shape = a.shape();
  RecordOp(name, {a}, &out, [shape, dim, scale](const Tensor& g) {
    return std::vector<Tensor>{ExpandAlong(g, shape, dim, scale)};
  });
  return out;
}

// Float64 softmax / log-softmax (gradient checks, golden tests): double accumulation per column.
void SoftmaxReference(const Tensor& a, Tensor* out, const DimSplit& s, int rows, bool log, const char* name) {
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    T* y = out->data<T>();
    ParallelFor(0, rows, 256, [&](int b, int e) {
      for (int idx = b; idx < e; ++idx) {
        const int64_t base = (idx / s.inner) * s.size * s.inner + idx % s.inner;
        double m = -std::numeric_limits<double>::infinity();
        for (int64_t k = 0; k < s.size; ++k) m = std::max(m, static_cast<double>(x[base + k * s.inner]));
        double z = 0.0;
        for (int64_t k = 0; k < s.size; ++k) z += std::exp(x[base + k * s.inner] - m);
        const double log_z = m + std::log(z);
        for (int64_t k = 0; k < s.size; ++k) {
          const double v = x[base + k * s.inner] - log_z;
          y[base + k * s.inner] = static_cast<T>(log ? v : std::exp(v));
        }
      }
    });
  });
}

void SoftmaxBackwardReference(const Tensor& g, const Tensor& y_saved, Tensor* gx, const DimSplit& s, int rows,
                              bool log, const char* name) {
  DispatchFloat(g.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    const T* pg = g.data<T>();
    const T* y = y_saved.data<T>();
    T* o = gx->data<T>();
    ParallelFor(0, rows, 256, [&](int b, int e) {
      for (int idx = b; idx < e; ++idx) {
        const int64_t base = (idx / s.inner) * s.size * s.inner + idx % s.inner;
        double acc = 0.0;
        for (int64_t k = 0; k < s.size; ++k) {
          const int64_t p = base + k * s.inner;
          acc += log ? pg[p] : pg[p] * y[p];
        }
        for (int64_t k = 0; k < s.size; ++k) {
          const int64_t p = base + k * s.inner;
          // softmax: y (g - <g, y>); log_softmax: g - softmax * sum(g)
          o[p] = static_cast<T>(log ? pg[p] - std::exp(static_cast<double>(y[p])) * acc
                                    : y[p] * (pg[p] - acc));
        }
      }
    });
  });
}

// Float32 softmax / log-softmax: vectorised along the contiguous inner dimension in blocks of
// kSoftmaxBlock columns (a block of all `size` rows stays in L2 between the passes), or along the
// row itself when the softmax dim is the last one. Float accumulation; fixed block split, so the
// result does not depend on the thread count.
constexpr int64_t kSoftmaxBlock = 128;

// y[j] = x[j] - m[j] with streaming stores (the caller fences); the same subtraction on every
// path, so the result equals the plain loop's. Only called where kHaveStreamingStores.
inline void StreamDifferenceRow(const float* x, const float* m, float* y, int n) {
#if defined(__AVX2__) && defined(__FMA__)
  detail::MapStreamed(
      y, n, [&](int64_t j) { return _mm256_sub_ps(_mm256_loadu_ps(x + j), _mm256_loadu_ps(m + j)); },
      [&](int64_t j) { return x[j] - m[j]; }, /*fence=*/false);
#else
  for (int j = 0; j < n; ++j) y[j] = x[j] - m[j];
#endif
}

void SoftmaxForwardF32(const float* x, float* y, const DimSplit& s, bool log) {
  const int64_t size = s.size, inner = s.inner;
  if (inner == 1) {
    ParallelFor(0, detail::ToInt(s.outer, "Softmax"), 16, [&](int b, int e) {
      for (int64_t i = b; i < e; ++i) {
        const float* xr = x + i * size;
        float* yr = y + i * size;
        float m = -std::numeric_limits<float>::infinity();
        for (int64_t k = 0; k < size; ++k) m = std::max(m, xr[k]);
        const float z = detail::ExpSubRow(xr, m, log ? nullptr : yr, static_cast<int>(size));
        if (log) {
          const float log_z = m + std::log(z);
          for (int64_t k = 0; k < size; ++k) yr[k] = xr[k] - log_z;
        } else {
          const float inv = 1.0f / z;
          for (int64_t k = 0; k < size; ++k) yr[k] *= inv;
        }
      }
    });
    return;
  }
  const int64_t blocks = (inner + kSoftmaxBlock - 1) / kSoftmaxBlock;
  // log-softmax writes y once, in its last pass: stream it where it cannot stay in cache (it is
  // then not read from DRAM before being overwritten). softmax re-reads y, so it keeps plain stores.
  const bool stream = log && detail::kHaveStreamingStores &&
                      s.outer * size * inner * static_cast<int64_t>(sizeof(float)) >= detail::kStreamMinBytes;
  ParallelFor(0, detail::ToInt(s.outer * blocks, "Softmax"), 1, [&](int b, int e) {
    alignas(64) float m[kSoftmaxBlock], z[kSoftmaxBlock];
    for (int job = b; job < e; ++job) {
      const int64_t i = job / blocks, j0 = (job % blocks) * kSoftmaxBlock;
      const int n = static_cast<int>(std::min(kSoftmaxBlock, inner - j0));
      const float* xb = x + i * size * inner + j0;
      float* yb = y + i * size * inner + j0;
      for (int j = 0; j < n; ++j) m[j] = xb[j], z[j] = 0.0f;
      for (int64_t k = 1; k < size; ++k) {
        const float* xr = xb + k * inner;
        // std::max(m[j], xr[j]) by value: the reference it returns made GCC load through a chosen
        // pointer, a compare and branch per element (not vectorised); the select is the same
        // (NaN in m stays, NaN in x is skipped, -0 vs +0 keeps m).
        for (int j = 0; j < n; ++j) {
          const float v = xr[j];
          m[j] = m[j] < v ? v : m[j];
        }
      }
      detail::ExpSubAccumulateRows(xb, inner, size, m, log ? nullptr : yb, z, n);
      if (log) {
        for (int j = 0; j < n; ++j) m[j] += std::log(z[j]);  // m becomes log-sum-exp
        for (int64_t k = 0; k < size; ++k) {
          const float* xr = xb + k * inner;
          float* yr = yb + k * inner;
          if (stream) {
            StreamDifferenceRow(xr, m, yr, n);
          } else {
            for (int j = 0; j < n; ++j) yr[j] = xr[j] - m[j];
          }
        }
      } else {
        for (int j = 0; j < n; ++j) z[j] = 1.0f / z[j];
        for (int64_t k = 0; k < size; ++k) {
          float* yr = yb + k * inner;
          for (int j = 0; j < n; ++j) yr[j] *= z[j];
        }
      }
    }
    if (stream) detail::StreamFence();
  });
}

// softmax: gx = y (g - <g, y>); log_softmax: gx = g - exp(y) sum(g); same blocking as forward.
void SoftmaxBackwardF32(const float* g, const float* y, float* o, const DimSplit& s, bool log) {
  const int64_t size = s.size, inner = s.inner;
  if (inner == 1) {
    ParallelFor(0, detail::ToInt(s.outer, "Softmax"), 16, [&](int b, int e) {
      for (int64_t i = b; i < e; ++i) {
        const float* gr = g + i * size;
        const float* yr = y + i * size;
        float* orow = o + i * size;
        float acc = 0.0f;
        if (log) {
          for (int64_t k = 0; k < size; ++k) acc += gr[k];
          detail::ExpArray(yr, orow, static_cast<int>(size));
          for (int64_t k = 0; k < size; ++k) orow[k] = gr[k] - orow[k] * acc;
        } else {
          for (int64_t k = 0; k < size; ++k) acc += gr[k] * yr[k];
          for (int64_t k = 0; k < size; ++k) orow[k] = yr[k] * (gr[k] - acc);
        }
      }
    });
    return;
  }
  const int64_t blocks = (inner + kSoftmaxBlock - 1) / kSoftmaxBlock;
  ParallelFor(0, detail::ToInt(s.outer * blocks, "Softmax"), 1, [&](int b, int e) {
    alignas(64) float acc[kSoftmaxBlock];
    for (int job = b; job < e; ++job) {
      const int64_t i = job / blocks, j0 = (job % blocks) * kSoftmaxBlock;
      const int n = static_cast<int>(std::min(kSoftmaxBlock, inner - j0));
      const int64_t base = i * size * inner + j0;
      for (int j = 0; j < n; ++j) acc[j] = 0.0f;
      for (int64_t k = 0; k < size; ++k) {
        const float* gr = g + base + k * inner;
        const float* yr = y + base + k * inner;
        if (log) {
          for (int j = 0; j < n; ++j) acc[j] += gr[j];
        } else {
          for (int j = 0; j < n; ++j) acc[j] += gr[j] * yr[j];
        }
      }
      for (int64_t k = 0; k < size; ++k) {
        const float* gr = g + base + k * inner;
        const float* yr = y + base + k * inner;
        float* orow = o + base + k * inner;
        if (log) {
          detail::ExpArray(yr, orow, n);
          for (int j = 0; j < n; ++j) orow[j] = gr[j] - orow[j] * acc[j];
        } else {
          for (int j = 0; j < n; ++j) orow[j] = yr[j] * (gr[j] - acc[j]);
        }
      }
    }
  });
}

Tensor SoftmaxImpl(const Tensor& a, int dim, bool log, const char* name) {
  detail::CheckFloatTensor(a, name, "input");
  dim = detail::NormalizeDim(dim, a.dim(), name);
  const DimSplit s = detail::SplitAt(a.shape(), dim);
  Tensor out = Tensor::Empty(a.shape(), a.dtype());
  const int rows = detail::ToInt(s.outer * s.inner, name);
  if (a.dtype() == DType::kF32) {
    SoftmaxForwardF32(a.data<float>(), out.data<float>(), s, log);
  } else {
    SoftmaxReference(a, &out, s, rows, log, name);
  }
  const Tensor y_saved = out.Detach();
  RecordOp(name, {a}, &out, [y_saved, s, rows, log, name](const Tensor& g) {
    Tensor gx = Tensor::Empty(g.shape(), g.dtype());
    if (g.dtype() == DType::kF32) {
      SoftmaxBackwardF32(g.data<float>(), y_saved.data<float>(), gx.data<float>(), s, log);
    } else {
      SoftmaxBackwardReference(g, y_saved, &gx, s, rows, log, name);
    }
    return std::vector<Tensor>{gx};
  });
  return out;
}
}  // namespace

Tensor Sum(const Tensor& a) { return SumAll(a, 1.0, "Sum"); }
Tensor Mean(const Tensor& a) {
  detail::CheckFloatTensor(a, "Mean", "input");
  if (a.numel() == 0) throw InvalidArgument("Mean: empty tensor " + ShapeString(a.shape()));
  return SumAll(a, 1.0 / static_cast<double>(a.numel()), "Mean");
}
Tensor Sum(const Tensor& a, int dim, bool keep_dim) { return SumDim(a, dim, keep_dim, false, "Sum"); }
Tensor Mean(const Tensor& a, int dim, bool keep_dim) { return SumDim(a, dim, keep_dim, true, "Mean"); }
Tensor Softmax(const Tensor& a, int dim) { return SoftmaxImpl(a, dim, false, "Softmax"); }
Tensor LogSoftmax(const Tensor& a, int dim) { return SoftmaxImpl(a, dim, true, "LogSoftmax"); }

Tensor Dot(const Tensor& a, const Tensor& b) {
  detail::CheckSameShape(a, b, "Dot");
  return Sum(Mul(a, b));
}

Tensor Argmax(const Tensor& a, int dim) {
  detail::CheckFloatTensor(a, "Argmax", "input");
  dim = detail::NormalizeDim(dim, a.dim(), "Argmax");
  const DimSplit s = detail::SplitAt(a.shape(), dim);
  if (s.size == 0) throw InvalidArgument("Argmax: empty dim in " + ShapeString(a.shape()));
  Shape out_shape = a.shape();
  out_shape.erase(out_shape.begin() + dim);
  Tensor out = Tensor::Empty(out_shape, DType::kI64);
  int64_t* o = out.data<int64_t>();
  DispatchFloat(a.dtype(), "Argmax", [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    ParallelFor(0, detail::ToInt(s.outer * s.inner, "Argmax"), 256, [&](int b, int e) {
      for (int idx = b; idx < e; ++idx) {
        const int64_t base = (idx / s.inner) * s.size * s.inner + idx % s.inner;
        int64_t best = 0;
        for (int64_t k = 1; k < s.size; ++k) {
          if (x[base + k * s.inner] > x[base + best * s.inner]) best = k;
        }
        o[idx] = best;
      }
    });
  });
  return out;
}

}  // namespace stereo::nn
