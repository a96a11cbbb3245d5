// Training losses: masked smooth-L1 (fused, with its backward rule) and the Laplacian
// cross-entropy (composed from differentiable ops; the target distribution is a constant).
#include <cmath>

#include "op_util.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
using detail::DispatchFloat;

Tensor MaskedSmoothL1(const Tensor& pred, const Tensor& target, const Tensor& mask) {
  const char* op = "MaskedSmoothL1";
  detail::CheckFloatTensor(pred, op, "pred");
  detail::CheckFloatTensor(target, op, "target");
  detail::CheckFloatTensor(mask, op, "mask");
  detail::CheckSameDType(pred, target, op);
  detail::CheckSameShape(pred, target, op);
  detail::CheckSameShape(pred, mask, op);
  const int64_t n = pred.numel();
  int64_t valid = 0;
  for (int64_t i = 0; i < n; ++i) valid += mask.Get(i) != 0.0;
  Tensor out = Tensor::Zeros({}, pred.dtype());
  const double inv = valid > 0 ? 1.0 / static_cast<double>(valid) : 0.0;
  DispatchFloat(pred.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* p = pred.data<T>();
    const T* t = target.data<T>();
    double acc = 0.0;  // sequential: a fixed order keeps the sum thread-count independent
    for (int64_t i = 0; i < n; ++i) {
      if (mask.Get(i) == 0.0) continue;
      const double d = std::fabs(static_cast<double>(p[i]) - t[i]);
      acc += d < 1.0 ? 0.5 * d * d : d - 0.5;
    }
    out.data<T>()[0] = static_cast<T>(acc * inv);
  });
  const Tensor ps = pred.Detach(), ts = target.Detach(), ms = mask.Detach();
  RecordOp(op, {pred, target}, &out, [=](const Tensor& g) {
    Tensor gp = Tensor::Zeros(ps.shape(), g.dtype());
    const double scale = g.item() * inv;
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* p = ps.data<T>();
      const T* t = ts.data<T>();
      T* o = gp.data<T>();
      for (int64_t i = 0; i < n; ++i) {
        if (ms.Get(i) == 0.0) continue;
        const double d = static_cast<double>(p[i]) - t[i];
        o[i] = static_cast<T>(scale * (std::fabs(d) < 1.0 ? d : (d > 0 ? 1.0 : -1.0)));
      }
    });
    return std::vector<Tensor>{gp, Neg(gp)};
  });
  return out;
}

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
  // Constant weights q_d * valid / count, so that the loss is -sum(weights * log_prob).
  Tensor weights = Tensor::Zeros(log_prob.shape(), log_prob.dtype());
  int64_t valid = 0;
  for (int64_t i = 0; i < n * h * w; ++i) valid += !mask.defined() || mask.Get(i) != 0.0;
  const double inv = valid > 0 ? 1.0 / static_cast<double>(valid) : 0.0;
  DispatchFloat(log_prob.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    T* q = weights.data<T>();
    std::vector<double> dist(dn);
    for (int64_t bn = 0; bn < n; ++bn)
      for (int64_t p = 0; p < h * w; ++p) {
        const int64_t i = bn * h * w + p;
        if (mask.defined() && mask.Get(i) == 0.0) continue;
        const double g = gt.Get(i);
        // Shifted by the smallest distance so that far-away ground truth cannot underflow.
        double nearest = std::fabs(g);
        for (int64_t d = 0; d < dn; ++d) nearest = std::min(nearest, std::fabs(static_cast<double>(d) - g));
        double z = 0.0;
        for (int64_t d = 0; d < dn; ++d) z += dist[d] = std::exp(-(std::fabs(static_cast<double>(d) - g) - nearest) / b);
        for (int64_t d = 0; d < dn; ++d) q[(bn * dn + d) * h * w + p] = static_cast<T>(dist[d] / z * inv);
      }
  });
  return Neg(Dot(log_prob, weights));
}

}  // namespace stereo::nn
