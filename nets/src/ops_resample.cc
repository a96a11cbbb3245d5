// Max pooling, nearest 2x upsampling, bilinear/trilinear interpolation and grid_sample, with
// their backward rules. Interpolation follows PyTorch's index arithmetic exactly.
#include <array>
#include <cmath>
#include <limits>

#include "op_util.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;

// For each output index along one axis: the two source indices and the weight of the second.
struct AxisWeights {
  std::vector<int64_t> i0, i1;
  std::vector<double> lambda;
};

AxisWeights LinearAxis(int64_t in, int64_t out, bool align_corners) {
  AxisWeights a;
  a.i0.resize(out);
  a.i1.resize(out);
  a.lambda.resize(out);
  for (int64_t o = 0; o < out; ++o) {
    double src;
    if (align_corners) {
      src = out > 1 ? static_cast<double>(o) * static_cast<double>(in - 1) / static_cast<double>(out - 1) : 0.0;
    } else {
      src = (static_cast<double>(o) + 0.5) * static_cast<double>(in) / static_cast<double>(out) - 0.5;
      if (src < 0.0) src = 0.0;
    }
    int64_t i0 = static_cast<int64_t>(src);
    if (i0 > in - 1) i0 = in - 1;
    a.i0[o] = i0;
    a.i1[o] = std::min(i0 + 1, in - 1);
    a.lambda[o] = src - static_cast<double>(i0);
  }
  return a;
}

// Separable linear interpolation of planes (nc) x in[0] x in[1] x in[2] to out sizes.
Tensor Interpolate(const char* op, const Tensor& x, const Shape& out_shape, const int64_t* in, const int64_t* out,
                   bool align_corners) {
  const AxisWeights ad = LinearAxis(in[0], out[0], align_corners);
  const AxisWeights ah = LinearAxis(in[1], out[1], align_corners);
  const AxisWeights aw = LinearAxis(in[2], out[2], align_corners);
  const int64_t planes = x.shape()[0] * x.shape()[1];
  const int64_t in_plane = in[0] * in[1] * in[2], out_plane = out[0] * out[1] * out[2];
  Tensor y = Tensor::Empty(out_shape, x.dtype());
  const std::array<int64_t, 3> ins{in[0], in[1], in[2]};  // by value: the rule outlives `in`
  // Visits the 8 (or fewer distinct) taps of every output element: f(out_index, in_index, weight).
  auto for_taps = [=](int64_t od, int64_t oh, int64_t ow, auto f) {
    const int64_t ds[2] = {ad.i0[od], ad.i1[od]}, hs[2] = {ah.i0[oh], ah.i1[oh]}, ws[2] = {aw.i0[ow], aw.i1[ow]};
    const double dl[2] = {1.0 - ad.lambda[od], ad.lambda[od]}, hl[2] = {1.0 - ah.lambda[oh], ah.lambda[oh]},
                 wl[2] = {1.0 - aw.lambda[ow], aw.lambda[ow]};
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int c = 0; c < 2; ++c) f((ds[a] * ins[1] + hs[b]) * ins[2] + ws[c], dl[a] * hl[b] * wl[c]);
  };
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* py = y.data<T>();
    ParallelFor(0, detail::ToInt(planes, op), 1, [&](int b, int e) {
      for (int p = b; p < e; ++p) {
        const T* src = px + p * in_plane;
        T* dst = py + p * out_plane;
        for (int64_t od = 0; od < out[0]; ++od)
          for (int64_t oh = 0; oh < out[1]; ++oh)
            for (int64_t ow = 0; ow < out[2]; ++ow) {
              double acc = 0.0;
              for_taps(od, oh, ow, [&](int64_t i, double w) { acc += w * src[i]; });
              dst[(od * out[1] + oh) * out[2] + ow] = static_cast<T>(acc);
            }
      }
    });
  });
  const Shape x_shape = x.shape();
  std::array<int64_t, 3> outs{out[0], out[1], out[2]};
  RecordOp(op, {x}, &y, [=](const Tensor& g) {
    Tensor gx = Tensor::Zeros(x_shape, g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, detail::ToInt(planes, op), 1, [&](int b, int e) {
        for (int p = b; p < e; ++p) {
          const T* src = pg + p * out_plane;
          T* dst = o + p * in_plane;
          for (int64_t od = 0; od < outs[0]; ++od)
            for (int64_t oh = 0; oh < outs[1]; ++oh)
              for (int64_t ow = 0; ow < outs[2]; ++ow) {
                const T gv = src[(od * outs[1] + oh) * outs[2] + ow];
                for_taps(od, oh, ow, [&](int64_t i, double w) { dst[i] += static_cast<T>(w * gv); });
              }
        }
      });
    });
    return std::vector<Tensor>{gx};
  });
  return y;
}

}  // namespace

Tensor InterpolateBilinear(const Tensor& x, int64_t out_h, int64_t out_w, bool align_corners) {
  detail::CheckFloatTensor(x, "InterpolateBilinear", "input");
  detail::CheckDim(x, 4, "InterpolateBilinear", "input");
  if (out_h < 1 || out_w < 1) {
    throw InvalidArgument("InterpolateBilinear: output size " + std::to_string(out_h) + "x" + std::to_string(out_w) +
                          " must be positive");
  }
  const int64_t in[3] = {1, x.shape()[2], x.shape()[3]}, out[3] = {1, out_h, out_w};
  return Interpolate("InterpolateBilinear", x, {x.shape()[0], x.shape()[1], out_h, out_w}, in, out, align_corners);
}

Tensor InterpolateTrilinear(const Tensor& x, int64_t out_d, int64_t out_h, int64_t out_w, bool align_corners) {
  detail::CheckFloatTensor(x, "InterpolateTrilinear", "input");
  detail::CheckDim(x, 5, "InterpolateTrilinear", "input");
  if (out_d < 1 || out_h < 1 || out_w < 1) {
    throw InvalidArgument("InterpolateTrilinear: output size must be positive");
  }
  const int64_t in[3] = {x.shape()[2], x.shape()[3], x.shape()[4]}, out[3] = {out_d, out_h, out_w};
  return Interpolate("InterpolateTrilinear", x, {x.shape()[0], x.shape()[1], out_d, out_h, out_w}, in, out,
                     align_corners);
}

Tensor MaxPool2d(const Tensor& x, int kernel, int stride, int padding) {
  const char* op = "MaxPool2d";
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckDim(x, 4, op, "input");
  if (kernel < 1 || stride < 1 || padding < 0 || 2 * padding > kernel) {
    throw InvalidArgument("MaxPool2d: kernel " + std::to_string(kernel) + ", stride " + std::to_string(stride) +
                          ", padding " + std::to_string(padding) + " (need >= 1, >= 1, 0..kernel/2)");
  }
  const int64_t h = x.shape()[2], w = x.shape()[3];
  const int64_t oh = (h + 2 * padding - kernel) / stride + 1, ow = (w + 2 * padding - kernel) / stride + 1;
  if (oh < 1 || ow < 1) throw InvalidArgument("MaxPool2d: input " + ShapeString(x.shape()) + " smaller than the kernel");
  const int64_t planes = x.shape()[0] * x.shape()[1];
  Tensor y = Tensor::Empty({x.shape()[0], x.shape()[1], oh, ow}, x.dtype());
  auto argmax = std::make_shared<std::vector<int64_t>>(static_cast<size_t>(planes * oh * ow));
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* py = y.data<T>();
    ParallelFor(0, detail::ToInt(planes, op), 1, [&](int b, int e) {
      for (int p = b; p < e; ++p) {
        for (int64_t i = 0; i < oh; ++i)
          for (int64_t j = 0; j < ow; ++j) {
            T best = -std::numeric_limits<T>::infinity();
            int64_t best_index = -1;
            for (int64_t ki = 0; ki < kernel; ++ki) {
              const int64_t yy = i * stride - padding + ki;
              if (yy < 0 || yy >= h) continue;
              for (int64_t kj = 0; kj < kernel; ++kj) {
                const int64_t xx = j * stride - padding + kj;
                if (xx < 0 || xx >= w) continue;
                const T v = px[(p * h + yy) * w + xx];
                if (best_index < 0 || v > best) {
                  best = v;
                  best_index = yy * w + xx;
                }
              }
            }
            py[(p * oh + i) * ow + j] = best;
            (*argmax)[(p * oh + i) * ow + j] = best_index;
          }
      }
    });
  });
  const Shape x_shape = x.shape();
  RecordOp(op, {x}, &y, [=](const Tensor& g) {
    Tensor gx = Tensor::Zeros(x_shape, g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, detail::ToInt(planes, op), 1, [&](int b, int e) {
        for (int p = b; p < e; ++p)
          for (int64_t k = 0; k < oh * ow; ++k) o[p * h * w + (*argmax)[p * oh * ow + k]] += pg[p * oh * ow + k];
      });
    });
    return std::vector<Tensor>{gx};
  });
  return y;
}

Tensor UpsampleNearest2x(const Tensor& x) {
  const char* op = "UpsampleNearest2x";
  detail::CheckFloatTensor(x, op, "input");
  if (x.dim() != 4 && x.dim() != 5) throw InvalidArgument(std::string(op) + ": expected 4-D or 5-D input, got " + ShapeString(x.shape()));
  const int64_t h = x.size(-2), w = x.size(-1);
  const int64_t planes = x.numel() / (h * w);
  Shape out_shape = x.shape();
  out_shape[x.dim() - 2] *= 2;
  out_shape[x.dim() - 1] *= 2;
  Tensor y = Tensor::Empty(out_shape, x.dtype());
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* py = y.data<T>();
    ParallelFor(0, detail::ToInt(planes, op), 1, [&](int b, int e) {
      for (int p = b; p < e; ++p)
        for (int64_t i = 0; i < 2 * h; ++i)
          for (int64_t j = 0; j < 2 * w; ++j) py[(p * 2 * h + i) * 2 * w + j] = px[(p * h + i / 2) * w + j / 2];
    });
  });
  const Shape x_shape = x.shape();
  RecordOp(op, {x}, &y, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(x_shape, g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, detail::ToInt(planes, op), 1, [&](int b, int e) {
        for (int p = b; p < e; ++p)
          for (int64_t i = 0; i < h; ++i)
            for (int64_t j = 0; j < w; ++j) {
              const T* q = pg + (p * 2 * h + 2 * i) * 2 * w + 2 * j;
              o[(p * h + i) * w + j] = q[0] + q[1] + q[2 * w] + q[2 * w + 1];
            }
      });
    });
    return std::vector<Tensor>{gx};
  });
  return y;
}

namespace {
double Unnormalize(double g, int64_t size, bool align_corners) {
  return align_corners ? (g + 1.0) / 2.0 * static_cast<double>(size - 1)
                       : ((g + 1.0) * static_cast<double>(size) - 1.0) / 2.0;
}
}  // namespace

Tensor GridSample(const Tensor& x, const Tensor& grid, bool align_corners) {
  const char* op = "GridSample";
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckFloatTensor(grid, op, "grid");
  detail::CheckSameDType(x, grid, op);
  detail::CheckDim(x, 4, op, "input");
  detail::CheckDim(grid, 4, op, "grid");
  if (grid.shape()[0] != x.shape()[0] || grid.shape()[3] != 2) {
    throw InvalidArgument("GridSample: grid " + ShapeString(grid.shape()) + " must be [N, Ho, Wo, 2] with N of input " +
                          ShapeString(x.shape()));
  }
  const int64_t n = x.shape()[0], c = x.shape()[1], h = x.shape()[2], w = x.shape()[3];
  const int64_t oh = grid.shape()[1], ow = grid.shape()[2];
  const int64_t pixels = oh * ow;
  Tensor y = Tensor::Empty({n, c, oh, ow}, x.dtype());
  // Visits the 4 bilinear taps of output pixel k of batch b: f(tap_y, tap_x, weight, dwdx, dwdy),
  // where the derivatives are with respect to the unnormalised source coordinates.
  auto for_taps = [=](const auto* pgrid, int64_t b, int64_t k, auto f) {
    const double sx = Unnormalize(pgrid[(b * pixels + k) * 2], w, align_corners);
    const double sy = Unnormalize(pgrid[(b * pixels + k) * 2 + 1], h, align_corners);
    // Far outside (or NaN): every tap is padding. Also keeps the integer casts below defined.
    if (!(sx > -2.0 && sx < static_cast<double>(w) + 1.0 && sy > -2.0 && sy < static_cast<double>(h) + 1.0)) return;
    const double fx = std::floor(sx), fy = std::floor(sy);
    const int64_t x0 = static_cast<int64_t>(fx), y0 = static_cast<int64_t>(fy);
    const double tx = sx - fx, ty = sy - fy;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const int64_t yy = y0 + dy, xx = x0 + dx;
        if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;  // zeros padding
        const double wx = dx ? tx : 1.0 - tx, wy = dy ? ty : 1.0 - ty;
        f(yy, xx, wx * wy, (dx ? 1.0 : -1.0) * wy, (dy ? 1.0 : -1.0) * wx);
      }
  };
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    const T* pgrid = grid.data<T>();
    T* py = y.data<T>();
    ParallelFor(0, detail::ToInt(n * c, op), 1, [&](int bgn, int end) {
      for (int job = bgn; job < end; ++job) {
        const int64_t b = job / c;
        const T* src = px + job * h * w;
        for (int64_t k = 0; k < pixels; ++k) {
          double acc = 0.0;
          for_taps(pgrid, b, k, [&](int64_t yy, int64_t xx, double wt, double, double) { acc += wt * src[yy * w + xx]; });
          py[job * pixels + k] = static_cast<T>(acc);
        }
      }
    });
  });
  const Tensor xs = x.Detach(), gs = grid.Detach();
  const bool need_x = x.requires_grad(), need_grid = grid.requires_grad();
  RecordOp(op, {x, grid}, &y, [=](const Tensor& g) {
    Tensor gx, ggrid;
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* pgrid = gs.data<T>();
      const T* px = xs.data<T>();
      if (need_x) {
        gx = Tensor::Zeros(xs.shape(), g.dtype());
        T* o = gx.data<T>();
        ParallelFor(0, detail::ToInt(n * c, op), 1, [&](int bgn, int end) {
          for (int job = bgn; job < end; ++job) {
            const int64_t b = job / c;
            for (int64_t k = 0; k < pixels; ++k) {
              const T gv = pg[job * pixels + k];
              for_taps(pgrid, b, k, [&](int64_t yy, int64_t xx, double wt, double, double) {
                o[job * h * w + yy * w + xx] += static_cast<T>(wt * gv);
              });
            }
          }
        });
      }
      if (need_grid) {
        ggrid = Tensor::Empty(gs.shape(), g.dtype());
        T* o = ggrid.data<T>();
        const double scale_x = align_corners ? (w - 1) / 2.0 : w / 2.0;
        const double scale_y = align_corners ? (h - 1) / 2.0 : h / 2.0;
        ParallelFor(0, detail::ToInt(n * pixels, op), 256, [&](int bgn, int end) {
          for (int job = bgn; job < end; ++job) {
            const int64_t b = job / pixels, k = job % pixels;
            double gxs = 0.0, gys = 0.0;
            for (int64_t ch = 0; ch < c; ++ch) {
              const T* src = px + (b * c + ch) * h * w;
              const double gv = pg[(b * c + ch) * pixels + k];
              for_taps(pgrid, b, k, [&](int64_t yy, int64_t xx, double, double dwx, double dwy) {
                gxs += gv * dwx * src[yy * w + xx];
                gys += gv * dwy * src[yy * w + xx];
              });
            }
            o[job * 2] = static_cast<T>(gxs * scale_x);
            o[job * 2 + 1] = static_cast<T>(gys * scale_y);
          }
        });
      }
    });
    return std::vector<Tensor>{gx, ggrid};
  });
  return y;
}

}  // namespace stereo::nn
