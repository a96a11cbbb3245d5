// Max pooling, nearest 2x upsampling, bilinear/trilinear interpolation and grid_sample, with
// their backward rules. Interpolation follows PyTorch's index arithmetic exactly.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "op_util.h"
#include "stereo/nn/autograd.h"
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

// The axis weights as T: source rows/columns and the weight of each tap.
template <typename T>
struct AxisTaps {
  std::vector<int64_t> i0, i1;
  std::vector<T> w0, w1;
  explicit AxisTaps(const AxisWeights& a) : i0(a.i0), i1(a.i1) {
    for (double l : a.lambda) {
      w0.push_back(static_cast<T>(1.0 - l));
      w1.push_back(static_cast<T>(l));
    }
  }
};

// Output rows per forward chunk: the W-interpolated input rows a chunk needs stay in L1/L2.
constexpr int64_t kRowsPerChunk = 32;

// Separable linear interpolation of planes (nc) x in[0] x in[1] x in[2] to out sizes.
// Forward: a chunk is (plane, output depth, block of output rows); it interpolates along W the
// input rows its block touches at the two source depths, then each output row is two contiguous
// lerps (H, then D). Backward is the transpose: a chunk per (plane, input depth) gathers the
// output-gradient rows whose depth taps hit it, scatters them along H into W-sized rows, then
// along W into its input slice, so every input-gradient element has one writer.
// row_range = [row_begin, row_end) of the output's H axis (the whole axis: {0, out[1]}); a part
// computes exactly the values of those rows of the whole output, and records no backward.
Tensor Interpolate(const char* op, const Tensor& x, const Shape& out_shape, const int64_t* in, const int64_t* out,
                   bool align_corners, std::pair<int64_t, int64_t> row_range) {
  const AxisWeights ad = LinearAxis(in[0], out[0], align_corners);
  const AxisWeights ah = LinearAxis(in[1], out[1], align_corners);
  const AxisWeights aw = LinearAxis(in[2], out[2], align_corners);
  const int64_t planes = x.shape()[0] * x.shape()[1];
  const std::array<int64_t, 3> ins{in[0], in[1], in[2]}, outs{out[0], out[1], out[2]};
  const int64_t in_plane = ins[0] * ins[1] * ins[2];
  const int64_t out_rows = row_range.second - row_range.first, out_plane = outs[0] * out_rows * outs[2];
  const int64_t blocks = (out_rows + kRowsPerChunk - 1) / kRowsPerChunk;
  Shape y_shape = out_shape;
  y_shape[y_shape.size() - 2] = out_rows;
  Tensor y = Tensor::Empty(y_shape, x.dtype());
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const AxisTaps<T> td(ad), th(ah), tw(aw);
    const T* px = x.data<T>();
    T* py = y.data<T>();
    ParallelFor(0, detail::ToInt(planes * outs[0] * blocks, op), 1, [&](int b, int e) {
      // W-interpolated input rows [h_lo, h_hi] at the two source depths.
      std::vector<T> rows;
      for (int job = b; job < e; ++job) {
        const int64_t blk = job % blocks, od = (job / blocks) % outs[0], p = job / (blocks * outs[0]);
        const int64_t oh_lo = row_range.first + blk * kRowsPerChunk;
        const int64_t oh_hi = std::min(row_range.second, oh_lo + kRowsPerChunk);
        const int64_t h_lo = th.i0[oh_lo], h_hi = th.i1[oh_hi - 1];
        const int64_t nh = h_hi - h_lo + 1, ow_n = outs[2];
        rows.resize(static_cast<size_t>(2 * nh * ow_n));
        const int64_t depth[2] = {td.i0[od], td.i1[od]};
        for (int s = 0; s < 2; ++s) {
          for (int64_t hh = 0; hh < nh; ++hh) {
            const T* src = px + p * in_plane + (depth[s] * ins[1] + h_lo + hh) * ins[2];
            T* dst = rows.data() + (s * nh + hh) * ow_n;
            for (int64_t ow = 0; ow < ow_n; ++ow) dst[ow] = tw.w0[ow] * src[tw.i0[ow]] + tw.w1[ow] * src[tw.i1[ow]];
          }
        }
        const T wd0 = td.w0[od], wd1 = td.w1[od];
        for (int64_t oh = oh_lo; oh < oh_hi; ++oh) {
          const T* a0 = rows.data() + (th.i0[oh] - h_lo) * ow_n;
          const T* a1 = rows.data() + (th.i1[oh] - h_lo) * ow_n;
          const T* b0 = a0 + nh * ow_n;
          const T* b1 = a1 + nh * ow_n;
          const T wh0 = th.w0[oh], wh1 = th.w1[oh];
          T* dst = py + p * out_plane + (od * out_rows + oh - row_range.first) * ow_n;
          for (int64_t ow = 0; ow < ow_n; ++ow) {
            dst[ow] = wd0 * (wh0 * a0[ow] + wh1 * a1[ow]) + wd1 * (wh0 * b0[ow] + wh1 * b1[ow]);
          }
        }
      }
    });
  });
  if (out_rows != outs[1]) return y;  // a part of the rows: inference only (checked by the caller)
  const Shape x_shape = x.shape();
  RecordOp(op, {x}, &y, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(x_shape, g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const AxisTaps<T> td(ad), th(ah), tw(aw);
      // For each input depth: the output depths that tap it and with which weight.
      std::vector<std::vector<std::pair<int64_t, T>>> depth_taps(static_cast<size_t>(ins[0]));
      for (int64_t od = 0; od < outs[0]; ++od) {
        depth_taps[td.i0[od]].push_back({od, td.w0[od]});
        depth_taps[td.i1[od]].push_back({od, td.w1[od]});
      }
      const T* pg = g.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, detail::ToInt(planes * ins[0], op), 1, [&](int b, int e) {
        const int64_t ow_n = outs[2];
        std::vector<T> row(static_cast<size_t>(ow_n)), hrows(static_cast<size_t>(ins[1] * ow_n));
        for (int job = b; job < e; ++job) {
          const int64_t d = job % ins[0], p = job / ins[0];
          const auto& taps = depth_taps[d];
          std::fill(hrows.begin(), hrows.end(), T(0));
          for (int64_t oh = 0; oh < outs[1]; ++oh) {
            // The D-transpose of output row oh into this depth.
            std::fill(row.begin(), row.end(), T(0));
            for (const auto& [od, wd] : taps) {
              const T* grow = pg + p * out_plane + (od * outs[1] + oh) * ow_n;
              for (int64_t ow = 0; ow < ow_n; ++ow) row[ow] += wd * grow[ow];
            }
            T* h0 = hrows.data() + th.i0[oh] * ow_n;
            T* h1 = hrows.data() + th.i1[oh] * ow_n;
            const T wh0 = th.w0[oh], wh1 = th.w1[oh];
            for (int64_t ow = 0; ow < ow_n; ++ow) h0[ow] += wh0 * row[ow];
            for (int64_t ow = 0; ow < ow_n; ++ow) h1[ow] += wh1 * row[ow];
          }
          for (int64_t hh = 0; hh < ins[1]; ++hh) {
            T* dst = o + p * in_plane + (d * ins[1] + hh) * ins[2];
            std::fill(dst, dst + ins[2], T(0));
            const T* src = hrows.data() + hh * ow_n;
            for (int64_t ow = 0; ow < ow_n; ++ow) {
              dst[tw.i0[ow]] += tw.w0[ow] * src[ow];
              dst[tw.i1[ow]] += tw.w1[ow] * src[ow];
            }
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
  return Interpolate("InterpolateBilinear", x, {x.shape()[0], x.shape()[1], out_h, out_w}, in, out, align_corners,
                     {0, out_h});
}

Tensor InterpolateTrilinear(const Tensor& x, int64_t out_d, int64_t out_h, int64_t out_w, bool align_corners) {
  detail::CheckFloatTensor(x, "InterpolateTrilinear", "input");
  detail::CheckDim(x, 5, "InterpolateTrilinear", "input");
  if (out_d < 1 || out_h < 1 || out_w < 1) {
    throw InvalidArgument("InterpolateTrilinear: output size must be positive");
  }
  const int64_t in[3] = {x.shape()[2], x.shape()[3], x.shape()[4]}, out[3] = {out_d, out_h, out_w};
  return Interpolate("InterpolateTrilinear", x, {x.shape()[0], x.shape()[1], out_d, out_h, out_w}, in, out,
                     align_corners, {0, out_h});
}

Tensor InterpolateTrilinearRows(const Tensor& x, int64_t out_d, int64_t out_h, int64_t out_w, bool align_corners,
                                int64_t row_begin, int64_t row_end) {
  const char* op = "InterpolateTrilinearRows";
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckDim(x, 5, op, "input");
  if (out_d < 1 || out_h < 1 || out_w < 1) throw InvalidArgument("InterpolateTrilinearRows: output size must be positive");
  if (row_begin < 0 || row_end > out_h || row_begin >= row_end) {
    throw InvalidArgument("InterpolateTrilinearRows: rows [" + std::to_string(row_begin) + ", " +
                          std::to_string(row_end) + ") are not a non-empty part of 0.." + std::to_string(out_h));
  }
  if (GradEnabled() && x.requires_grad()) {
    throw InvalidArgument("InterpolateTrilinearRows: inference only (no backward); the input requires a gradient");
  }
  const int64_t in[3] = {x.shape()[2], x.shape()[3], x.shape()[4]}, out[3] = {out_d, out_h, out_w};
  return Interpolate(op, x, {x.shape()[0], x.shape()[1], out_d, out_h, out_w}, in, out, align_corners,
                     {row_begin, row_end});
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
// The bilinear taps of one grid point: corner (x0, y0), fractions, and which of the 4 corners
// (00, 01, 10, 11 as dy, dx) are inside the image (zeros padding outside).
template <typename T>
struct Taps {
  int64_t x0 = 0, y0 = 0;
  T tx = 0, ty = 0;
  bool in[4] = {false, false, false, false};
  bool any = false;
};

// A normalised grid coordinate in [-1, 1] as a pixel coordinate along a dimension of `size`.
template <typename T>
[[gnu::always_inline]] inline T GridCoord(T g, int64_t size, bool align_corners) {
  return align_corners ? (g + T(1)) / T(2) * static_cast<T>(size - 1) : ((g + T(1)) * static_cast<T>(size) - T(1)) / T(2);
}

template <typename T>
[[gnu::always_inline]] inline Taps<T> GridTaps(T gx, T gy, int64_t h, int64_t w, bool align_corners) {
  const T sx = GridCoord(gx, w, align_corners);
  const T sy = GridCoord(gy, h, align_corners);
  Taps<T> t;
  // Far outside (or NaN): every tap is padding. Also keeps the integer casts below defined.
  if (!(sx > T(-2) && sx < static_cast<T>(w) + T(1) && sy > T(-2) && sy < static_cast<T>(h) + T(1))) return t;
  const T fx = std::floor(sx), fy = std::floor(sy);
  t.x0 = static_cast<int64_t>(fx);
  t.y0 = static_cast<int64_t>(fy);
  t.tx = sx - fx;
  t.ty = sy - fy;
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int64_t yy = t.y0 + dy, xx = t.x0 + dx;
      t.in[dy * 2 + dx] = yy >= 0 && yy < h && xx >= 0 && xx < w;
      t.any = t.any || t.in[dy * 2 + dx];
    }
  return t;
}

// Output pixels per chunk of the pixel-parallel passes.
constexpr int kGridGrain = 2048;
// Below this many (batch, channel) planes the input-gradient scatter is split into this many
// pixel slices per plane (private buffers, summed in order).
constexpr int64_t kGridScatterSlices = 8;
}  // namespace

// Bilinear grid_sample. Taps are computed once per output pixel and shared by all channels.
// Forward and the grid gradient run in pixel chunks; the input gradient (a scatter) runs one chunk
// per (batch, channel) plane in pixel order, so its sums have a fixed order.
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
  const int64_t pixels = oh * ow, plane = h * w;
  Tensor y = Tensor::Empty({n, c, oh, ow}, x.dtype());
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    const T* pgrid = grid.data<T>();
    T* py = y.data<T>();
    ParallelFor(0, detail::ToInt(n * pixels, op), kGridGrain, [&](int bgn, int end) {
      int64_t b = bgn / pixels, k = bgn % pixels;  // advanced incrementally: no division per pixel
      const T fw = static_cast<T>(w), fh = static_cast<T>(h);
      for (int job = bgn; job < end; ++job, ++k) {
        if (k == pixels) k = 0, ++b;
        const T sx = GridCoord(pgrid[2 * job], w, align_corners);
        const T sy = GridCoord(pgrid[2 * job + 1], h, align_corners);
        T* out = py + b * c * pixels + k;
        // Far outside (or NaN): every tap is padding (as GridTaps).
        if (!(sx > T(-2) && sx < fw + T(1) && sy > T(-2) && sy < fh + T(1))) {
          for (int64_t ch = 0; ch < c; ++ch) out[ch * pixels] = T(0);
          continue;
        }
        const T fx = std::floor(sx), fy = std::floor(sy);
        const int64_t x0 = static_cast<int64_t>(fx), y0 = static_cast<int64_t>(fy);
        const T tx = sx - fx, ty = sy - fy;
        const bool vx0 = x0 >= 0 && x0 < w, vx1 = x0 + 1 >= 0 && x0 + 1 < w;
        const bool vy0 = y0 >= 0 && y0 < h, vy1 = y0 + 1 >= 0 && y0 + 1 < h;
        const T wx0 = vx0 ? T(1) - tx : T(0), wx1 = vx1 ? tx : T(0);
        const T wy0 = vy0 ? T(1) - ty : T(0), wy1 = vy1 ? ty : T(0);
        // A corner outside has weight 0 but must still be addressable: clamp its index.
        const int64_t xa = vx0 ? x0 : 0, xb = vx1 ? x0 + 1 : 0, ya = vy0 ? y0 : 0, yb = vy1 ? y0 + 1 : 0;
        const int64_t o00 = ya * w + xa, o01 = ya * w + xb, o10 = yb * w + xa, o11 = yb * w + xb;
        const T w00 = wy0 * wx0, w01 = wy0 * wx1, w10 = wy1 * wx0, w11 = wy1 * wx1;
        const T* src = px + b * c * plane;
        for (int64_t ch = 0; ch < c; ++ch) {
          const T* sp = src + ch * plane;
          out[ch * pixels] = w00 * sp[o00] + w01 * sp[o01] + w10 * sp[o10] + w11 * sp[o11];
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
      const T scale_x = static_cast<T>(align_corners ? (w - 1) / 2.0 : w / 2.0);
      const T scale_y = static_cast<T>(align_corners ? (h - 1) / 2.0 : h / 2.0);
      T* grid_out = nullptr;
      if (need_grid) {
        ggrid = Tensor::Empty(gs.shape(), g.dtype());
        grid_out = ggrid.data<T>();
      }
      // The grid gradient of output pixel `job` (batch b, pixel k) from its taps: a sum over channels.
      auto grid_gradient = [&](int64_t job, int64_t b, int64_t k, const Taps<T>& t) {
        T gxs = 0, gys = 0;
        if (t.any) {
          const int64_t xa = std::clamp<int64_t>(t.x0, 0, w - 1), xb = std::clamp<int64_t>(t.x0 + 1, 0, w - 1);
          const int64_t ya = std::clamp<int64_t>(t.y0, 0, h - 1), yb = std::clamp<int64_t>(t.y0 + 1, 0, h - 1);
          const int64_t o00 = ya * w + xa, o01 = ya * w + xb, o10 = yb * w + xa, o11 = yb * w + xb;
          const T m00 = t.in[0] ? T(1) : T(0), m01 = t.in[1] ? T(1) : T(0);
          const T m10 = t.in[2] ? T(1) : T(0), m11 = t.in[3] ? T(1) : T(0);
          for (int64_t ch = 0; ch < c; ++ch) {
            const T* s = px + (b * c + ch) * plane;
            const T gv = pg[(b * c + ch) * pixels + k];
            const T v00 = m00 * s[o00], v01 = m01 * s[o01], v10 = m10 * s[o10], v11 = m11 * s[o11];
            // d/dx: (v01 - v00)(1 - ty) + (v11 - v10) ty; d/dy: (v10 - v00)(1 - tx) + (v11 - v01) tx.
            gxs += gv * ((v01 - v00) * (T(1) - t.ty) + (v11 - v10) * t.ty);
            gys += gv * ((v10 - v00) * (T(1) - t.tx) + (v11 - v01) * t.tx);
          }
        }
        grid_out[job * 2] = gxs * scale_x;
        grid_out[job * 2 + 1] = gys * scale_y;
      };
      // With one channel the scatter visits every output pixel once, so it also writes the grid
      // gradient from the same taps (one pass over the grid instead of two).
      const bool fused_grid = need_grid && c == 1;
      if (need_x) {
        gx = Tensor::Empty(xs.shape(), g.dtype());
        T* o = gx.data<T>();
        // Scatter of output slice [k0, k1) of plane `job` into dst, in pixel order. Only input rows
        // [row0, row1) can receive taps; they are zeroed here.
        auto scatter = [&](int64_t job, int64_t k0, int64_t k1, T* dst, int64_t row0, int64_t row1) {
          const int64_t b = job / c;
          const T* gp = pg + job * pixels;
          std::fill(dst + row0 * w, dst + row1 * w, T(0));
          for (int64_t k = k0; k < k1; ++k) {
            const Taps<T> t = GridTaps<T>(pgrid[2 * (b * pixels + k)], pgrid[2 * (b * pixels + k) + 1], h, w, align_corners);
            if (fused_grid) grid_gradient(b * pixels + k, b, k, t);
            if (!t.any) continue;
            const T gv = gp[k];
            const int64_t base = t.y0 * w + t.x0;
            if (t.in[0]) dst[base] += (T(1) - t.tx) * (T(1) - t.ty) * gv;
            if (t.in[1]) dst[base + 1] += t.tx * (T(1) - t.ty) * gv;
            if (t.in[2]) dst[base + w] += (T(1) - t.tx) * t.ty * gv;
            if (t.in[3]) dst[base + w + 1] += t.tx * t.ty * gv;
          }
        };
        const int64_t planes = n * c;
        if (planes >= kGridScatterSlices) {
          ParallelFor(0, detail::ToInt(planes, op), 1, [&](int bgn, int end) {
            for (int job = bgn; job < end; ++job) scatter(job, 0, pixels, o + job * plane, 0, h);
          });
        } else {
          // Few planes (LaC samples a 1-channel disparity): each plane's pixels go in a fixed number
          // of slices, each scattered into its own buffer, then summed in slice order. The split
          // depends on the shape only, so the result is the same for any thread count. A slice
          // only zeroes and contributes the band of input rows its grid points can reach (for a
          // local grid, about 1/slices of the plane), bounded from the grid's y range.
          const int64_t slices = kGridScatterSlices, per = (pixels + slices - 1) / slices;
          Tensor partial = Tensor::Empty({planes, slices, plane}, g.dtype());
          T* pp = partial.data<T>();
          std::vector<int64_t> row0(planes * slices), row1(planes * slices);  // [row0, row1) per slice
          ParallelFor(0, detail::ToInt(planes * slices, op), 1, [&](int bgn, int end) {
            for (int job = bgn; job < end; ++job) {
              const int64_t pl = job / slices, sl = job % slices, b = pl / c;
              const int64_t k0 = std::min(pixels, sl * per), k1 = std::min(pixels, (sl + 1) * per);
              T lo = std::numeric_limits<T>::infinity(), hi = -lo;  // NaN coordinates are ignored
              for (int64_t k = k0; k < k1; ++k) {
                const T sy = GridCoord(pgrid[2 * (b * pixels + k) + 1], h, align_corners);
                lo = std::fmin(lo, sy);
                hi = std::fmax(hi, sy);
              }
              // Taps land on rows floor(sy) and floor(sy) + 1, and only inside [0, h).
              row0[job] = lo <= hi ? std::clamp<int64_t>(static_cast<int64_t>(std::floor(std::fmax(lo, T(-2)))), 0, h) : 0;
              row1[job] = lo <= hi ? std::clamp<int64_t>(static_cast<int64_t>(std::floor(std::fmin(hi, static_cast<T>(h)))) + 2, 0, h) : 0;
              if (row1[job] < row0[job]) row1[job] = row0[job];
              scatter(pl, k0, k1, pp + job * plane, row0[job], row1[job]);
            }
          });
          ParallelFor(0, detail::ToInt(planes * h, op), 8, [&](int bgn, int end) {
            for (int r = bgn; r < end; ++r) {
              const int64_t pl = r / h, y = r % h;
              T* out = o + pl * plane + y * w;
              bool first = true;
              for (int64_t sl = 0; sl < slices; ++sl) {
                const int64_t job = pl * slices + sl;
                if (y < row0[job] || y >= row1[job]) continue;  // this slice wrote nothing here
                const T* src = pp + job * plane + y * w;
                if (first) {
                  std::copy(src, src + w, out);
                  first = false;
                } else {
                  for (int64_t i = 0; i < w; ++i) out[i] += src[i];
                }
              }
              if (first) std::fill(out, out + w, T(0));
            }
          });
        }
      }
      if (need_grid && !(fused_grid && need_x)) {
        ParallelFor(0, detail::ToInt(n * pixels, op), kGridGrain, [&](int bgn, int end) {
          int64_t b = bgn / pixels, k = bgn % pixels;
          for (int job = bgn; job < end; ++job, ++k) {
            if (k == pixels) k = 0, ++b;
            grid_gradient(job, b, k, GridTaps<T>(pgrid[2 * job], pgrid[2 * job + 1], h, w, align_corners));
          }
        });
      }
    });
    return std::vector<Tensor>{gx, ggrid};
  });
  return y;
}

}  // namespace stereo::nn
