// Training losses, fused with their backward rules: masked smooth-L1 and the Laplacian
// cross-entropy. Both sum per-block partials (fixed blocks, combined in block order), so the
// loss does not depend on the thread count.
#include <algorithm>
#include <cmath>
#include <type_traits>
#include <vector>

#include "op_util.h"
#include "simd_math.h"
#include "stereo/nn/ops.h"
#include "streaming_store.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;

constexpr int kLossGrain = 4096;  // elements (smooth-L1) per parallel block

// The mask as the loss's own dtype (it may be any float dtype), or undefined.
Tensor MaskAs(const Tensor& mask, DType dtype) {
  return mask.defined() ? mask.Detach().To(dtype) : Tensor();
}

template <typename T>
int64_t CountValid(const T* mask, int64_t n) {
  if (mask == nullptr) return n;
  int64_t valid = 0;
  for (int64_t i = 0; i < n; ++i) valid += mask[i] != T(0);
  return valid;
}

}  // namespace

Tensor MaskedSmoothL1(const Tensor& pred, const Tensor& target, const Tensor& mask) {
  const char* op = "MaskedSmoothL1";
  detail::CheckFloatTensor(pred, op, "pred");
  detail::CheckFloatTensor(target, op, "target");
  detail::CheckFloatTensor(mask, op, "mask");
  detail::CheckSameDType(pred, target, op);
  detail::CheckSameShape(pred, target, op);
  detail::CheckSameShape(pred, mask, op);
  const int n = detail::ToInt(pred.numel(), op);
  const Tensor ms = MaskAs(mask, pred.dtype());
  Tensor out = Tensor::Zeros({}, pred.dtype());
  double inv = 0.0;
  DispatchFloat(pred.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* p = pred.data<T>();
    const T* t = target.data<T>();
    const T* m = ms.data<T>();
    const int64_t valid = CountValid(m, n);
    inv = valid > 0 ? 1.0 / static_cast<double>(valid) : 0.0;
    std::vector<double> partial((n + kLossGrain - 1) / kLossGrain, 0.0);
    ParallelFor(0, n, kLossGrain, [&](int b, int e) {
      double acc = 0.0;
      for (int i = b; i < e; ++i) {
        if (m[i] == T(0)) continue;
        const double d = std::fabs(static_cast<double>(p[i]) - t[i]);
        acc += d < 1.0 ? 0.5 * d * d : d - 0.5;
      }
      partial[b / kLossGrain] = acc;
    });
    double total = 0.0;
    for (double v : partial) total += v;
    out.data<T>()[0] = static_cast<T>(total * inv);
  });
  const Tensor ps = pred.Detach(), ts = target.Detach();
  const bool need_target = target.requires_grad();
  RecordOp(op, {pred, target}, &out, [=](const Tensor& g) {
    Tensor gp = Tensor::Empty(ps.shape(), g.dtype());
    const double scale = g.item() * inv;
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* p = ps.data<T>();
      const T* t = ts.data<T>();
      const T* m = ms.data<T>();
      T* o = gp.data<T>();
      ParallelFor(0, n, kLossGrain, [&](int b, int e) {
        for (int i = b; i < e; ++i) {
          const double d = static_cast<double>(p[i]) - t[i];
          o[i] = m[i] == T(0) ? T(0) : static_cast<T>(scale * (std::fabs(d) < 1.0 ? d : (d > 0 ? 1.0 : -1.0)));
        }
      });
    });
    return std::vector<Tensor>{gp, need_target ? Neg(gp) : Tensor()};
  });
  return out;
}

namespace {

// The Laplacian target q_d = exp(-|d - gt| / b) / Z over d = 0..D-1, evaluated as
// exp((nearest - |d - gt|) / b) with `nearest` the distance from gt to the closest candidate, so
// ground truth far outside the range cannot underflow every weight. Computed in the loss's type
// (float32: the vectorised exp of simd_math.h, ~2 ulp); pixels are processed in blocks of kBlock
// along a row of the H*W plane.
constexpr int kBlock = 1024;

struct CeLayout {
  int64_t n = 0, dn = 0, plane = 0;  // batch, disparities, H*W
  int64_t blocks_per_image() const { return (plane + kBlock - 1) / kBlock; }
};

template <typename T>
T NearestDistance(T g, int64_t dn) {
  const T last = static_cast<T>(dn - 1);
  if (g <= T(0)) return -g;
  if (g >= last) return g - last;
  const T f = std::floor(g);
  return std::min(g - f, f + T(1) - g);
}

// Weights e_d (unnormalised) of `count` pixels for one disparity d: e[j] = exp((near[j] - |d - g[j]|) * inv_b).
// float32: LaplaceExp (simd_math.h), its vector forms chosen at run time (a portable build
// runs them too); the same operations per element on every path.
template <typename T>
void LaplaceWeights(T d, const T* g, const T* near, T inv_b, T* e, int count) {
  if constexpr (std::is_same_v<T, float>) {
    detail::LaplaceExp(d, g, near, inv_b, e, count);
  } else {
    for (int j = 0; j < count; ++j) e[j] = std::exp((near[j] - std::fabs(d - g[j])) * inv_b);
  }
}

// One block: per-pixel Z (sum of weights) and the pixel losses' sum -sum_d q_d log p_d.
template <typename T>
double CeForwardBlock(const T* lp, const T* gt, const T* mask, const CeLayout& l, int64_t image, int64_t p0,
                      int count, T inv_b, T* z_out) {
  T g[kBlock], near[kBlock], e[kBlock], z[kBlock], dot[kBlock];
  for (int j = 0; j < count; ++j) {
    g[j] = gt[image * l.plane + p0 + j];
    near[j] = NearestDistance(g[j], l.dn);
    z[j] = dot[j] = T(0);
  }
  for (int64_t d = 0; d < l.dn; ++d) {
    LaplaceWeights(static_cast<T>(d), g, near, inv_b, e, count);
    const T* row = lp + (image * l.dn + d) * l.plane + p0;
    for (int j = 0; j < count; ++j) {
      z[j] += e[j];
      dot[j] = std::fma(e[j], row[j], dot[j]);
    }
  }
  double total = 0.0;
  for (int j = 0; j < count; ++j) {
    z_out[image * l.plane + p0 + j] = z[j];
    if (mask == nullptr || mask[image * l.plane + p0 + j] != T(0)) total -= static_cast<double>(dot[j] / z[j]);
  }
  return total;
}

// gx[d, p] = -scale * e_d(p) / Z(p) on valid pixels, 0 elsewhere.
template <typename T>
void CeBackwardBlock(const T* gt, const T* mask, const T* zs, const CeLayout& l, int64_t image, int64_t p0,
                     int count, T inv_b, T scale, bool stream, T* gx) {
  T g[kBlock], near[kBlock], e[kBlock], factor[kBlock];
  for (int j = 0; j < count; ++j) {
    const int64_t at = image * l.plane + p0 + j;
    g[j] = gt[at];
    near[j] = NearestDistance(g[j], l.dn);
    factor[j] = mask == nullptr || mask[at] != T(0) ? -scale / zs[at] : T(0);
  }
  for (int64_t d = 0; d < l.dn; ++d) {
    LaplaceWeights(static_cast<T>(d), g, near, inv_b, e, count);
    T* out = gx + (image * l.dn + d) * l.plane + p0;
#ifdef STEREO_NN_AVX2
    if constexpr (std::is_same_v<T, float>) {
      if (stream) {
        detail::MapStreamed(
            out, count, [&](int64_t j) { return _mm256_mul_ps(_mm256_loadu_ps(e + j), _mm256_loadu_ps(factor + j)); },
            [&](int64_t j) { return e[j] * factor[j]; }, /*fence=*/false);
        continue;
      }
    }
#endif
    (void)stream;
    for (int j = 0; j < count; ++j) out[j] = e[j] * factor[j];
  }
}

}  // namespace

Tensor LaplacianCrossEntropy(const Tensor& log_prob, const Tensor& gt, const Tensor& mask, double b) {
  const char* op = "LaplacianCrossEntropy";
  detail::CheckFloatTensor(log_prob, op, "log_prob");
  detail::CheckDim(log_prob, 4, op, "log_prob");
  detail::CheckFloatTensor(gt, op, "gt");
  detail::CheckDim(gt, 3, op, "gt");
  const int64_t n = log_prob.shape()[0], dn = log_prob.shape()[1], h = log_prob.shape()[2], w = log_prob.shape()[3];
  if (gt.shape() != Shape{n, h, w}) {
    throw InvalidArgument(std::string(op) + ": gt shape " + ShapeString(gt.shape()) + " does not match log_prob " +
                          ShapeString(log_prob.shape()) + " (expected [N, H, W])");
  }
  if (mask.defined()) {
    detail::CheckFloatTensor(mask, op, "mask");
    detail::CheckSameShape(gt, mask, op);
  }
  if (!(b > 0.0)) throw InvalidArgument(std::string(op) + ": b = " + std::to_string(b) + ", expected > 0");
  CeLayout l;
  l.n = n;
  l.dn = dn;
  l.plane = h * w;
  const Tensor gts = gt.Detach().To(log_prob.dtype());
  const Tensor ms = MaskAs(mask, log_prob.dtype());
  Tensor z = Tensor::Empty({n, h, w}, log_prob.dtype());  // per-pixel normaliser, kept for backward
  Tensor out = Tensor::Zeros({}, log_prob.dtype());
  const int blocks = detail::ToInt(n * l.blocks_per_image(), op);
  double inv = 0.0;
  DispatchFloat(log_prob.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* lp = log_prob.data<T>();
    const T* g = gts.data<T>();
    const T* m = ms.defined() ? ms.data<T>() : nullptr;
    T* zp = z.data<T>();
    const int64_t valid = CountValid(m, n * l.plane);
    inv = valid > 0 ? 1.0 / static_cast<double>(valid) : 0.0;
    std::vector<double> partial(blocks, 0.0);
    ParallelFor(0, blocks, 1, [&](int bb, int be) {
      for (int blk = bb; blk < be; ++blk) {
        const int64_t image = blk / l.blocks_per_image(), p0 = (blk % l.blocks_per_image()) * kBlock;
        const int count = static_cast<int>(std::min<int64_t>(kBlock, l.plane - p0));
        partial[blk] = CeForwardBlock(lp, g, m, l, image, p0, count, static_cast<T>(1.0 / b), zp);
      }
    });
    double total = 0.0;
    for (double v : partial) total += v;
    out.data<T>()[0] = static_cast<T>(total * inv);
  });
  const Shape shape = log_prob.shape();
  RecordOp(op, {log_prob}, &out, [=](const Tensor& grad) {
    Tensor gx = Tensor::Empty(shape, grad.dtype());
    const bool stream = static_cast<int64_t>(gx.nbytes()) >= detail::kStreamMinBytes;
    DispatchFloat(grad.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T scale = static_cast<T>(grad.item() * inv);
      const T* g = gts.data<T>();
      const T* m = ms.defined() ? ms.data<T>() : nullptr;
      const T* zp = z.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, blocks, 1, [&](int bb, int be) {
        for (int blk = bb; blk < be; ++blk) {
          const int64_t image = blk / l.blocks_per_image(), p0 = (blk % l.blocks_per_image()) * kBlock;
          const int count = static_cast<int>(std::min<int64_t>(kBlock, l.plane - p0));
          CeBackwardBlock(g, m, zp, l, image, p0, count, static_cast<T>(1.0 / b), scale, stream, o);
        }
        detail::StreamFence();  // the blocks' streamed rows are visible once this chunk ends
      });
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace stereo::nn
