// LaC ops: disparity regression (soft-argmin or the unimodal +-w window), the fused cost /
// disparity self-reassembling of CSR and DSR, and gradient scaling.
//
// CostReassemble never builds the K sampled copies of its input (the official code stacks them,
// K x the cost volume): each output row computes its K bilinear taps once into a small table and
// applies them to every channel plane. Backward recomputes the taps instead of saving them, so
// its extra memory is also independent of K.
#include <algorithm>
#include <cmath>
#include <vector>

#include "op_util.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;

// --- DisparityRegression -------------------------------------------------------------------------

// First maximum over d of prob[d][x] for one row (plane stride `plane`).
template <typename T>
void ArgmaxRow(const T* prob, int64_t depth, int64_t plane, int64_t w, int32_t* arg) {
  std::vector<T> best(prob, prob + w);
  std::fill(arg, arg + w, 0);
  for (int64_t d = 1; d < depth; ++d) {
    const T* p = prob + d * plane;
    for (int64_t x = 0; x < w; ++x) {
      if (p[x] > best[x]) {
        best[x] = p[x];
        arg[x] = static_cast<int32_t>(d);
      }
    }
  }
}

// Window sum s = sum_k p(i_k) + 1e-8 and the regressed value sum_k (p(i_k) / s) * i_k.
template <typename T>
void WindowRegress(const T* prob, int64_t depth, int64_t plane, int window, int32_t arg, T* s, T* out) {
  T sum = 0;
  for (int k = -window; k <= window; ++k) {
    const int64_t i = std::clamp<int64_t>(arg + k, 0, depth - 1);
    sum += prob[i * plane];
  }
  sum += static_cast<T>(1e-8);
  T value = 0;
  for (int k = -window; k <= window; ++k) {
    const int64_t i = std::clamp<int64_t>(arg + k, 0, depth - 1);
    value += (prob[i * plane] / sum) * static_cast<T>(i);
  }
  *s = sum;
  *out = value;
}

// --- CostReassemble ------------------------------------------------------------------------------

// One bilinear tap: four corner offsets into a plane (clamped to a valid index) and their masks
// (0 outside the image, as grid_sample's zero padding), the fractional position, and whether the
// unclamped sampling position was inside [0, size - 1] (where clamp passes the gradient).
template <typename T>
struct Tap {
  int32_t i00, i01, i10, i11;
  T b00, b01, b10, b11;
  T wx, wy;
  T pass_x, pass_y;
};

// Pixel coordinate that grid_sample (align_corners = false) reads for the clamped position p,
// computed in the same steps as the official code: g = p / (size - 1) * 2 - 1, u = ((g + 1) *
// size - 1) / 2. A size of 1 has only pixel 0.
template <typename T>
T SampleCoordinate(T p, int64_t size) {
  if (size == 1) return T(0);
  const T g = p / static_cast<T>(size - 1) * T(2) - T(1);
  return ((g + T(1)) * static_cast<T>(size) - T(1)) / T(2);
}

template <typename T>
Tap<T> MakeTap(int64_t y, int64_t x, T dy, T dx, int64_t h, int64_t w) {
  const T hi_y = static_cast<T>(h - 1), hi_x = static_cast<T>(w - 1);
  const T raw_y = static_cast<T>(y + 1) + dy, raw_x = static_cast<T>(x + 1) + dx;
  Tap<T> t;
  t.pass_y = (raw_y >= T(0) && raw_y <= hi_y) ? T(1) : T(0);
  t.pass_x = (raw_x >= T(0) && raw_x <= hi_x) ? T(1) : T(0);
  const T v = SampleCoordinate(std::clamp(raw_y, T(0), hi_y), h);
  const T u = SampleCoordinate(std::clamp(raw_x, T(0), hi_x), w);
  const T fy = std::floor(v), fx = std::floor(u);
  t.wy = v - fy;
  t.wx = u - fx;
  const int64_t y0 = static_cast<int64_t>(fy), x0 = static_cast<int64_t>(fx);
  const bool vy0 = y0 >= 0 && y0 < h, vy1 = y0 + 1 >= 0 && y0 + 1 < h;
  const bool vx0 = x0 >= 0 && x0 < w, vx1 = x0 + 1 >= 0 && x0 + 1 < w;
  auto index = [&](int64_t yy, int64_t xx, bool valid) {
    return valid ? static_cast<int32_t>(yy * w + xx) : 0;
  };
  t.i00 = index(y0, x0, vy0 && vx0);
  t.i01 = index(y0, x0 + 1, vy0 && vx1);
  t.i10 = index(y0 + 1, x0, vy1 && vx0);
  t.i11 = index(y0 + 1, x0 + 1, vy1 && vx1);
  t.b00 = (vy0 && vx0) ? T(1) : T(0);
  t.b01 = (vy0 && vx1) ? T(1) : T(0);
  t.b10 = (vy1 && vx0) ? T(1) : T(0);
  t.b11 = (vy1 && vx1) ? T(1) : T(0);
  return t;
}

template <typename T>
T Sample(const Tap<T>& t, const T* plane) {
  const T v00 = t.b00 * plane[t.i00], v01 = t.b01 * plane[t.i01];
  const T v10 = t.b10 * plane[t.i10], v11 = t.b11 * plane[t.i11];
  return (T(1) - t.wy) * ((T(1) - t.wx) * v00 + t.wx * v01) + t.wy * ((T(1) - t.wx) * v10 + t.wx * v11);
}

// Taps, modulations and normalisers of one output row: taps[k * w + x], m[k * w + x], z[x].
template <typename T>
struct RowTaps {
  std::vector<Tap<T>> taps;
  std::vector<T> m, z;

  void Build(const T* offset, const T* modulation, int64_t k_nodes, int64_t y, int64_t h, int64_t w) {
    const int64_t plane = h * w;
    taps.resize(static_cast<size_t>(k_nodes * w));
    m.resize(static_cast<size_t>(k_nodes * w));
    z.assign(static_cast<size_t>(w), T(0));
    for (int64_t k = 0; k < k_nodes; ++k) {
      const T* dy = offset + k * plane + y * w;
      const T* dx = offset + (k_nodes + k) * plane + y * w;
      const T* mk = modulation + k * plane + y * w;
      for (int64_t x = 0; x < w; ++x) {
        taps[k * w + x] = MakeTap(y, x, dy[x], dx[x], h, w);
        m[k * w + x] = mk[x];
        z[x] += mk[x];
      }
    }
    for (auto& v : z) v += static_cast<T>(1e-8);
  }
};

void CheckReassembleInputs(const Tensor& value, const Tensor& offset, const Tensor& modulation) {
  const char* op = "CostReassemble";
  detail::CheckFloatTensor(value, op, "value");
  detail::CheckFloatTensor(offset, op, "offset");
  detail::CheckFloatTensor(modulation, op, "modulation");
  detail::CheckSameDType(value, offset, op);
  detail::CheckSameDType(value, modulation, op);
  detail::CheckDim(value, 4, op, "value");
  detail::CheckDim(offset, 4, op, "offset");
  detail::CheckDim(modulation, 4, op, "modulation");
  const Shape& v = value.shape();
  const Shape& o = offset.shape();
  const Shape& m = modulation.shape();
  const bool ok = m[1] >= 1 && o[0] == v[0] && m[0] == v[0] && o[1] == 2 * m[1] && o[2] == v[2] &&
                  o[3] == v[3] && m[2] == v[2] && m[3] == v[3];
  if (!ok) {
    throw InvalidArgument(std::string(op) + ": value " + ShapeString(v) + ", offset " + ShapeString(o) +
                          ", modulation " + ShapeString(m) +
                          " (expected [N, C, H, W], [N, 2K, H, W], [N, K, H, W] with K >= 1)");
  }
  if (v[2] * v[3] > INT32_MAX) throw InvalidArgument(std::string(op) + ": plane too large");
}

// A probability volume N x D x H x W (float) and a window >= 0 (0: the whole range).
void CheckDistribution(const Tensor& prob, int window, const char* op) {
  detail::CheckFloatTensor(prob, op, "prob");
  detail::CheckDim(prob, 4, op, "prob");
  if (window < 0) throw InvalidArgument(std::string(op) + ": window = " + std::to_string(window) + ", expected >= 0");
}

}  // namespace

Tensor DisparityRegression(const Tensor& prob, int window) {
  const char* op = "DisparityRegression";
  CheckDistribution(prob, window, op);
  const int64_t n = prob.shape()[0], depth = prob.shape()[1], h = prob.shape()[2], w = prob.shape()[3];
  const int64_t plane = h * w;
  Tensor out = Tensor::Empty({n, h, w}, prob.dtype());
  std::vector<int32_t> args(window > 0 ? static_cast<size_t>(n * plane) : 0);
  const int rows = detail::ToInt(n * h, op);
  DispatchFloat(prob.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pp = prob.data<T>();
    T* po = out.data<T>();
    ParallelFor(0, rows, detail::kRowGrain, [&](int b, int e) {
      for (int row = b; row < e; ++row) {
        const int64_t bn = row / h, y = row % h;
        const T* base = pp + bn * depth * plane + y * w;
        T* orow = po + bn * plane + y * w;
        if (window == 0) {
          std::fill(orow, orow + w, T(0));
          for (int64_t d = 0; d < depth; ++d) {
            const T* p = base + d * plane;
            for (int64_t x = 0; x < w; ++x) orow[x] += p[x] * static_cast<T>(d);
          }
          continue;
        }
        int32_t* arg = args.data() + bn * plane + y * w;
        ArgmaxRow(base, depth, plane, w, arg);
        for (int64_t x = 0; x < w; ++x) {
          T s;
          WindowRegress(base + x, depth, plane, window, arg[x], &s, &orow[x]);
        }
      }
    });
  });
  const Tensor ps = prob.Detach();
  auto saved_args = std::make_shared<std::vector<int32_t>>(std::move(args));
  RecordOp(op, {prob}, &out, [=](const Tensor& g) {
    Tensor gp = Tensor::Zeros(ps.shape(), g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* pp = ps.data<T>();
      T* o = gp.data<T>();
      ParallelFor(0, rows, detail::kRowGrain, [&](int b, int e) {
        for (int row = b; row < e; ++row) {
          const int64_t bn = row / h, y = row % h;
          const T* grow = pg + bn * plane + y * w;
          T* gbase = o + bn * depth * plane + y * w;
          if (window == 0) {
            for (int64_t d = 0; d < depth; ++d) {
              T* gd = gbase + d * plane;
              for (int64_t x = 0; x < w; ++x) gd[x] = grow[x] * static_cast<T>(d);
            }
            continue;
          }
          const T* base = pp + bn * depth * plane + y * w;
          const int32_t* arg = saved_args->data() + bn * plane + y * w;
          for (int64_t x = 0; x < w; ++x) {
            T s, value;
            WindowRegress(base + x, depth, plane, window, arg[x], &s, &value);
            for (int k = -window; k <= window; ++k) {
              const int64_t i = std::clamp<int64_t>(arg[x] + k, 0, depth - 1);
              gbase[i * plane + x] += grow[x] * (static_cast<T>(i) - value) / s;
            }
          }
        }
      });
    });
    return std::vector<Tensor>{gp};
  });
  return out;
}

Tensor WindowMass(const Tensor& prob, int window) {
  const char* op = "WindowMass";
  CheckDistribution(prob, window, op);
  const int64_t n = prob.shape()[0], depth = prob.shape()[1], h = prob.shape()[2], w = prob.shape()[3];
  const int64_t plane = h * w, reach = window > 0 ? window : depth;
  Tensor out = Tensor::Empty({n, h, w}, prob.dtype());
  DispatchFloat(prob.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pp = prob.data<T>();
    T* po = out.data<T>();
    ParallelFor(0, detail::ToInt(n * h, op), detail::kRowGrain, [&](int b, int e) {
      std::vector<int32_t> arg(static_cast<size_t>(w));
      for (int row = b; row < e; ++row) {
        const int64_t bn = row / h, y = row % h;
        const T* base = pp + bn * depth * plane + y * w;
        ArgmaxRow(base, depth, plane, w, arg.data());
        for (int64_t x = 0; x < w; ++x) {
          T mass = 0;
          const int64_t lo = std::max<int64_t>(0, arg[x] - reach), hi = std::min<int64_t>(depth - 1, arg[x] + reach);
          for (int64_t k = lo; k <= hi; ++k) mass += base[k * plane + x];
          po[bn * plane + y * w + x] = std::clamp(mass, T(0), T(1));
        }
      }
    });
  });
  return out;
}

namespace {

// Output rows [y0, y1) of CostReassemble (N x C x (y1 - y0) x W); every row's values do not
// depend on which other rows are computed.
Tensor ReassembleRows(const char* op, const Tensor& value, const Tensor& offset, const Tensor& modulation, int64_t y0,
                      int64_t y1) {
  const int64_t n = value.shape()[0], c = value.shape()[1], h = value.shape()[2], w = value.shape()[3];
  const int64_t k_nodes = modulation.shape()[1], plane = h * w, out_h = y1 - y0, out_plane = out_h * w;
  Tensor out = Tensor::Empty({n, c, out_h, w}, value.dtype());
  const int rows = detail::ToInt(n * out_h, op);
  DispatchFloat(value.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pv = value.data<T>();
    const T* po = offset.data<T>();
    const T* pm = modulation.data<T>();
    T* pout = out.data<T>();
    ParallelFor(0, rows, detail::kRowGrain, [&](int b, int e) {
      RowTaps<T> row_taps;
      for (int row = b; row < e; ++row) {
        const int64_t bn = row / out_h, y = y0 + row % out_h;
        row_taps.Build(po + bn * 2 * k_nodes * plane, pm + bn * k_nodes * plane, k_nodes, y, h, w);
        for (int64_t ch = 0; ch < c; ++ch) {
          const T* src = pv + (bn * c + ch) * plane;
          T* dst = pout + (bn * c + ch) * out_plane + (y - y0) * w;
          for (int64_t x = 0; x < w; ++x) {
            T acc = 0;
            for (int64_t k = 0; k < k_nodes; ++k) {
              acc += row_taps.m[k * w + x] * Sample(row_taps.taps[k * w + x], src);
            }
            dst[x] = acc / row_taps.z[x];
          }
        }
      }
    });
  });
  return out;
}

}  // namespace

Tensor CostReassembleRows(const Tensor& value, const Tensor& offset, const Tensor& modulation, int64_t row_begin,
                          int64_t row_end) {
  const char* op = "CostReassembleRows";
  CheckReassembleInputs(value, offset, modulation);
  const int64_t h = value.shape()[2];
  if (row_begin < 0 || row_end > h || row_begin >= row_end) {
    throw InvalidArgument(std::string(op) + ": rows [" + std::to_string(row_begin) + ", " + std::to_string(row_end) +
                          ") are not a non-empty part of 0.." + std::to_string(h));
  }
  if (GradEnabled() && (value.requires_grad() || offset.requires_grad() || modulation.requires_grad())) {
    throw InvalidArgument(std::string(op) + ": inference only (no backward); an input requires a gradient");
  }
  return ReassembleRows(op, value, offset, modulation, row_begin, row_end);
}

Tensor CostReassemble(const Tensor& value, const Tensor& offset, const Tensor& modulation) {
  const char* op = "CostReassemble";
  CheckReassembleInputs(value, offset, modulation);
  const int64_t n = value.shape()[0], c = value.shape()[1], h = value.shape()[2], w = value.shape()[3];
  const int64_t k_nodes = modulation.shape()[1], plane = h * w;
  const int rows = detail::ToInt(n * h, op);
  Tensor out = ReassembleRows(op, value, offset, modulation, 0, h);
  const Tensor vs = value.Detach(), os = offset.Detach(), ms = modulation.Detach();
  const bool need_v = value.requires_grad(), need_o = offset.requires_grad(), need_m = modulation.requires_grad();
  RecordOp(op, {value, offset, modulation}, &out, [=](const Tensor& g) {
    Tensor gv = need_v ? Tensor::Empty(vs.shape(), g.dtype()) : Tensor();
    Tensor go = need_o ? Tensor::Empty(os.shape(), g.dtype()) : Tensor();
    Tensor gm = need_m ? Tensor::Empty(ms.shape(), g.dtype()) : Tensor();
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* pv = vs.data<T>();
      const T* po = os.data<T>();
      const T* pm = ms.data<T>();
      // Offsets and modulations: per output row, summed over the channels in order.
      if (need_o || need_m) {
        T* out_o = need_o ? go.data<T>() : nullptr;
        T* out_m = need_m ? gm.data<T>() : nullptr;
        const T scale_y = h > 1 ? static_cast<T>(h) / static_cast<T>(h - 1) : T(0);
        const T scale_x = w > 1 ? static_cast<T>(w) / static_cast<T>(w - 1) : T(0);
        ParallelFor(0, rows, detail::kRowGrain, [&](int b, int e) {
          RowTaps<T> rt;
          std::vector<T> acc_m, acc_u, acc_v, samples(static_cast<size_t>(k_nodes));
          for (int row = b; row < e; ++row) {
            const int64_t bn = row / h, y = row % h;
            rt.Build(po + bn * 2 * k_nodes * plane, pm + bn * k_nodes * plane, k_nodes, y, h, w);
            acc_m.assign(static_cast<size_t>(k_nodes * w), T(0));
            acc_u.assign(static_cast<size_t>(k_nodes * w), T(0));
            acc_v.assign(static_cast<size_t>(k_nodes * w), T(0));
            for (int64_t ch = 0; ch < c; ++ch) {
              const T* src = pv + (bn * c + ch) * plane;
              const T* grow = pg + (bn * c + ch) * plane + y * w;
              for (int64_t x = 0; x < w; ++x) {
                T weighted = 0;
                for (int64_t k = 0; k < k_nodes; ++k) {
                  samples[k] = Sample(rt.taps[k * w + x], src);
                  weighted += rt.m[k * w + x] * samples[k];
                }
                const T z = rt.z[x], result = weighted / z, gz = grow[x] / z;
                for (int64_t k = 0; k < k_nodes; ++k) {
                  const Tap<T>& t = rt.taps[k * w + x];
                  const T v00 = t.b00 * src[t.i00], v01 = t.b01 * src[t.i01];
                  const T v10 = t.b10 * src[t.i10], v11 = t.b11 * src[t.i11];
                  const T du = (T(1) - t.wy) * (v01 - v00) + t.wy * (v11 - v10);
                  const T dv = (T(1) - t.wx) * (v10 - v00) + t.wx * (v11 - v01);
                  acc_m[k * w + x] += gz * (samples[k] - result);
                  acc_u[k * w + x] += gz * rt.m[k * w + x] * du;
                  acc_v[k * w + x] += gz * rt.m[k * w + x] * dv;
                }
              }
            }
            for (int64_t k = 0; k < k_nodes; ++k) {
              for (int64_t x = 0; x < w; ++x) {
                const Tap<T>& t = rt.taps[k * w + x];
                if (out_m != nullptr) out_m[(bn * k_nodes + k) * plane + y * w + x] = acc_m[k * w + x];
                if (out_o != nullptr) {
                  out_o[(bn * 2 * k_nodes + k) * plane + y * w + x] = acc_v[k * w + x] * scale_y * t.pass_y;
                  out_o[(bn * 2 * k_nodes + k_nodes + k) * plane + y * w + x] = acc_u[k * w + x] * scale_x * t.pass_x;
                }
              }
            }
          }
        });
      }
      // Values: a scatter, so each task owns a block of channel planes and walks every row in
      // order (one writer per gradient element, a fixed summation order).
      if (need_v) {
        T* out_v = gv.data<T>();
        constexpr int64_t kPlanesPerTask = 8;
        const int64_t blocks = (c + kPlanesPerTask - 1) / kPlanesPerTask;
        ParallelFor(0, detail::ToInt(n * blocks, op), 1, [&](int b, int e) {
          RowTaps<T> rt;
          for (int job = b; job < e; ++job) {
            const int64_t bn = job / blocks, c0 = (job % blocks) * kPlanesPerTask;
            const int64_t c1 = std::min(c, c0 + kPlanesPerTask);
            std::fill(out_v + (bn * c + c0) * plane, out_v + (bn * c + c1) * plane, T(0));
            for (int64_t y = 0; y < h; ++y) {
              rt.Build(po + bn * 2 * k_nodes * plane, pm + bn * k_nodes * plane, k_nodes, y, h, w);
              for (int64_t ch = c0; ch < c1; ++ch) {
                T* dst = out_v + (bn * c + ch) * plane;
                const T* grow = pg + (bn * c + ch) * plane + y * w;
                for (int64_t x = 0; x < w; ++x) {
                  const T gz = grow[x] / rt.z[x];
                  for (int64_t k = 0; k < k_nodes; ++k) {
                    const Tap<T>& t = rt.taps[k * w + x];
                    const T s = gz * rt.m[k * w + x];
                    dst[t.i00] += s * t.b00 * (T(1) - t.wy) * (T(1) - t.wx);
                    dst[t.i01] += s * t.b01 * (T(1) - t.wy) * t.wx;
                    dst[t.i10] += s * t.b10 * t.wy * (T(1) - t.wx);
                    dst[t.i11] += s * t.b11 * t.wy * t.wx;
                  }
                }
              }
            }
          }
        });
      }
    });
    return std::vector<Tensor>{gv, go, gm};
  });
  return out;
}

Tensor ScaleGradient(const Tensor& x, double scale) {
  const char* op = "ScaleGradient";
  detail::CheckFloatTensor(x, op, "input");
  if (!AnyRequiresGrad({x})) return x;
  Tensor out = x.Detach();
  RecordOp(op, {x}, &out, [scale](const Tensor& g) { return std::vector<Tensor>{MulScalar(g, scale)}; });
  return out;
}

}  // namespace stereo::nn
