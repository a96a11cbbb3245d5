// Batch normalisation and channel L2 normalisation, with their backward rules.
#include <algorithm>
#include <cmath>

#include "batchnorm_kernels.h"
#include "op_util.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "streaming_store.h"

namespace stereo::nn {
namespace {
using detail::DimSplit;
using detail::DispatchFloat;

void CheckChannelVector(const char* op, const char* what, const Tensor& t, int64_t channels) {
  if (!t.defined()) return;
  detail::CheckFloatTensor(t, op, what);
  if (t.dim() != 1 || t.shape()[0] != channels) {
    throw InvalidArgument(std::string(op) + ": " + what + " has shape " + ShapeString(t.shape()) +
                          ", expected [" + std::to_string(channels) + "]");
  }
}
}  // namespace

namespace {
Tensor BatchNormImpl(const Tensor& x, const Tensor& weight, const Tensor& bias, Tensor running_mean,
                     Tensor running_var, bool training, double momentum, double eps, bool reuse_x);
}  // namespace

Tensor BatchNorm(const Tensor& x, const Tensor& weight, const Tensor& bias, Tensor running_mean,
                 Tensor running_var, bool training, double momentum, double eps) {
  return BatchNormImpl(x, weight, bias, std::move(running_mean), std::move(running_var), training, momentum, eps,
                       false);
}

Tensor BatchNorm(Tensor&& x, const Tensor& weight, const Tensor& bias, Tensor running_mean, Tensor running_var,
                 bool training, double momentum, double eps) {
  const Tensor owned = std::move(x);  // the caller's handle lets go, so the result can be the only one
  return BatchNormImpl(owned, weight, bias, std::move(running_mean), std::move(running_var), training, momentum, eps,
                       true);
}

namespace {
// reuse_x: x was handed over; in eval mode (training needs x for the moments, then writes y) its
// buffer becomes the output when nothing else can see it. ChannelAffine reads each element
// before it writes it.
Tensor BatchNormImpl(const Tensor& x, const Tensor& weight, const Tensor& bias, Tensor running_mean,
                     Tensor running_var, bool training, double momentum, double eps, bool reuse_x) {
  const char* op = "BatchNorm";
  detail::CheckFloatTensor(x, op, "input");
  if (x.dim() != 4 && x.dim() != 5) {
    throw InvalidArgument(std::string(op) + ": expected a 4-D or 5-D input, got " + ShapeString(x.shape()));
  }
  const DimSplit s = detail::SplitAt(x.shape(), 1);
  const int64_t channels = s.size;
  CheckChannelVector(op, "weight", weight, channels);
  CheckChannelVector(op, "bias", bias, channels);
  CheckChannelVector(op, "running_mean", running_mean, channels);
  CheckChannelVector(op, "running_var", running_var, channels);
  if (weight.defined()) detail::CheckSameDType(x, weight, op);
  if (bias.defined()) detail::CheckSameDType(x, bias, op);
  if (!training && (!running_mean.defined() || !running_var.defined())) {
    throw InvalidArgument(std::string(op) + ": eval mode needs running_mean and running_var");
  }
  const int64_t count = s.outer * s.inner;  // values per channel
  if (training && count < 2) {
    throw InvalidArgument(std::string(op) + ": training needs more than 1 value per channel, input " +
                          ShapeString(x.shape()));
  }
  // y = (x - mean) * (invstd * w) + b per channel; xhat = (x - mean) * invstd.
  std::vector<double> mean(channels), invstd(channels);
  const bool records = AnyRequiresGrad({x, weight, bias});  // its argument list must be gone before IsSoleOwner
  const bool in_place = reuse_x && !training && !records && x.IsSoleOwner();
  Tensor y = in_place ? x : Tensor::Empty(x.shape(), x.dtype());
  detail::ChannelLayout layout;
  layout.outer = s.outer;
  layout.inner = s.inner;
  layout.stride = channels * s.inner;
  layout.stream = static_cast<int64_t>(y.nbytes()) >= detail::kStreamMinBytes;
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* py = y.data<T>();
    // Read on this thread: the flag is thread-local and the channel loop runs on workers.
    const bool update_running = !InRecompute();  // a replay must not count the batch twice
    ParallelFor(0, static_cast<int>(channels), 1, [&](int b, int e) {
      for (int c = b; c < e; ++c) {
        if (training) {
          double m = 0.0, var = 0.0;
          detail::ChannelMoments(px + c * s.inner, layout, &m, &var);
          mean[c] = m;
          invstd[c] = 1.0 / std::sqrt(var + eps);
          if (running_mean.defined() && update_running) {
            const double rm = running_mean.Get(c), rv = running_var.Get(c);
            const double unbiased = var * static_cast<double>(count) / static_cast<double>(count - 1);
            const double new_rm = (1.0 - momentum) * rm + momentum * m;
            const double new_rv = (1.0 - momentum) * rv + momentum * unbiased;
            if (running_mean.dtype() == DType::kF32) {
              running_mean.data<float>()[c] = static_cast<float>(new_rm);
              running_var.data<float>()[c] = static_cast<float>(new_rv);
            } else {
              running_mean.data<double>()[c] = new_rm;
              running_var.data<double>()[c] = new_rv;
            }
          }
        } else {
          mean[c] = running_mean.Get(c);
          invstd[c] = 1.0 / std::sqrt(running_var.Get(c) + eps);
        }
        const double w = weight.defined() ? weight.Get(c) : 1.0;
        const double sh = bias.defined() ? bias.Get(c) : 0.0;
        detail::ChannelAffine(px + c * s.inner, py + c * s.inner, layout, mean[c], static_cast<T>(invstd[c] * w),
                              static_cast<T>(sh));
      }
    });
  });
  const Tensor xs = x.Detach();
  const Tensor ws = weight.defined() ? weight.Detach() : Tensor();
  const bool need_x = x.requires_grad();
  const bool need_w = weight.defined() && weight.requires_grad();
  const bool need_b = bias.defined() && bias.requires_grad();
  RecordOp(op, {x, weight, bias}, &y, [=](const Tensor& g) {
    Tensor gx, gw, gb;
    if (need_x) gx = Tensor::Empty(xs.shape(), g.dtype());
    if (need_w) gw = Tensor::Empty({channels}, g.dtype());
    if (need_b) gb = Tensor::Empty({channels}, g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* px = xs.data<T>();
      T* o = need_x ? gx.data<T>() : nullptr;
      const bool need_sums = need_w || need_b || (need_x && training);
      ParallelFor(0, static_cast<int>(channels), 1, [&](int b, int e) {
        for (int c = b; c < e; ++c) {
          const int64_t at = c * s.inner;
          double sum_g = 0.0, sum_gc = 0.0;  // sum g, sum g * (x - mean)
          if (need_sums) detail::ChannelGradSums(pg + at, px + at, layout, mean[c], &sum_g, &sum_gc);
          const double sum_gx = sum_gc * invstd[c];  // sum g * xhat
          if (need_w) gw.data<T>()[c] = static_cast<T>(sum_gx);
          if (need_b) gb.data<T>()[c] = static_cast<T>(sum_g);
          if (!need_x) continue;
          const double w = ws.defined() ? ws.Get(c) : 1.0;
          const double scale = w * invstd[c];
          if (training) {
            // gx = w invstd (g - mean(g) - xhat mean(g xhat))
            const double n = static_cast<double>(count);
            detail::ChannelGradInput(pg + at, px + at, o + at, layout, mean[c], static_cast<T>(scale),
                                     static_cast<T>(sum_g / n), static_cast<T>(invstd[c] * sum_gx / n));
          } else {
            detail::ChannelGradInput<T>(pg + at, nullptr, o + at, layout, 0.0, static_cast<T>(scale), T(0), T(0));
          }
        }
      });
    });
    return std::vector<Tensor>{gx, gw, gb};
  });
  return y;
}
}  // namespace

// Pixels are processed in blocks of kPixelBlock along the contiguous inner dims, channel loop
// outside, so every inner loop runs over contiguous pixels and vectorises; each pixel's sums still
// add its channels in order (double), as the per-pixel loop would.
constexpr int64_t kPixelBlock = 256;

Tensor L2NormalizeChannels(const Tensor& x, double eps) {
  const char* op = "L2NormalizeChannels";
  detail::CheckFloatTensor(x, op, "input");
  if (x.dim() < 2) throw InvalidArgument(std::string(op) + ": expected at least 2 dims, got " + ShapeString(x.shape()));
  const DimSplit s = detail::SplitAt(x.shape(), 1);
  Tensor y = Tensor::Empty(x.shape(), x.dtype());
  Tensor norm = Tensor::Empty({s.outer, s.inner}, DType::kF64);  // max(||x||, eps) per pixel
  const int64_t blocks_per_image = (s.inner + kPixelBlock - 1) / kPixelBlock;
  const int blocks = detail::ToInt(s.outer * blocks_per_image, op);
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* py = y.data<T>();
    double* pn = norm.data<double>();
    ParallelFor(0, blocks, 1, [&](int b, int e) {
      double sq[kPixelBlock];
      for (int blk = b; blk < e; ++blk) {
        const int64_t image = blk / blocks_per_image, p0 = (blk % blocks_per_image) * kPixelBlock;
        const int64_t count = std::min(kPixelBlock, s.inner - p0);
        const T* xi = px + image * s.size * s.inner + p0;
        T* yi = py + image * s.size * s.inner + p0;
        double* ni = pn + image * s.inner + p0;
        for (int64_t j = 0; j < count; ++j) sq[j] = 0.0;
        for (int64_t c = 0; c < s.size; ++c) {
          const T* row = xi + c * s.inner;
          for (int64_t j = 0; j < count; ++j) sq[j] += static_cast<double>(row[j]) * row[j];
        }
        for (int64_t j = 0; j < count; ++j) ni[j] = std::max(std::sqrt(sq[j]), eps);
        for (int64_t c = 0; c < s.size; ++c) {
          const T* row = xi + c * s.inner;
          T* out = yi + c * s.inner;
          for (int64_t j = 0; j < count; ++j) out[j] = static_cast<T>(row[j] / ni[j]);
        }
      }
    });
  });
  const Tensor ys = y.Detach();
  RecordOp(op, {x}, &y, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(g.shape(), g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* py = ys.data<T>();
      const double* pn = norm.data<double>();
      T* o = gx.data<T>();
      ParallelFor(0, blocks, 1, [&](int b, int e) {
        double dot[kPixelBlock];
        for (int blk = b; blk < e; ++blk) {
          const int64_t image = blk / blocks_per_image, p0 = (blk % blocks_per_image) * kPixelBlock;
          const int64_t count = std::min(kPixelBlock, s.inner - p0);
          const int64_t base = image * s.size * s.inner + p0;
          const double* ni = pn + image * s.inner + p0;
          // Where the norm was clamped, y = x / eps is a linear map: no projection term.
          for (int64_t j = 0; j < count; ++j) dot[j] = 0.0;
          for (int64_t c = 0; c < s.size; ++c) {
            const T* grow = pg + base + c * s.inner;
            const T* yrow = py + base + c * s.inner;
            for (int64_t j = 0; j < count; ++j) dot[j] += static_cast<double>(grow[j]) * yrow[j];
          }
          for (int64_t j = 0; j < count; ++j) dot[j] = ni[j] <= eps ? 0.0 : dot[j];
          for (int64_t c = 0; c < s.size; ++c) {
            const T* grow = pg + base + c * s.inner;
            const T* yrow = py + base + c * s.inner;
            T* out = o + base + c * s.inner;
            for (int64_t j = 0; j < count; ++j) out[j] = static_cast<T>((grow[j] - dot[j] * yrow[j]) / ni[j]);
          }
        }
      });
    });
    return std::vector<Tensor>{gx};
  });
  return y;
}

}  // namespace stereo::nn
