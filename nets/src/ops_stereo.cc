// Stereo-specific fused ops: concatenation and group-wise correlation cost volumes, and LSP
// neighbour affinities. All are computed directly from the feature maps (no per-disparity copies).
#include "op_util.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;

void CheckPair(const char* op, const Tensor& left, const Tensor& right, int num_disparities) {
  detail::CheckFloatTensor(left, op, "left");
  detail::CheckFloatTensor(right, op, "right");
  detail::CheckSameDType(left, right, op);
  detail::CheckDim(left, 4, op, "left");
  detail::CheckSameShape(left, right, op);
  if (num_disparities < 1) {
    throw InvalidArgument(std::string(op) + ": num_disparities = " + std::to_string(num_disparities) + ", expected >= 1");
  }
}
}  // namespace

Tensor ConcatCostVolume(const Tensor& left, const Tensor& right, int num_disparities) {
  const char* op = "ConcatCostVolume";
  CheckPair(op, left, right, num_disparities);
  const int64_t n = left.shape()[0], c = left.shape()[1], h = left.shape()[2], w = left.shape()[3];
  const int64_t dn = num_disparities;
  Tensor vol = Tensor::Empty({n, 2 * c, dn, h, w}, left.dtype());
  // Plane (b, ch, d) of the volume: ch < c from left, ch >= c from right shifted by d.
  DispatchFloat(left.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pl = left.data<T>();
    const T* pr = right.data<T>();
    T* pv = vol.data<T>();
    ParallelFor(0, detail::ToInt(n * 2 * c * dn, op), 4, [&](int b, int e) {
      for (int job = b; job < e; ++job) {
        const int64_t d = job % dn, ch = (job / dn) % (2 * c), bn = job / (dn * 2 * c);
        const bool is_left = ch < c;
        const T* src = (is_left ? pl : pr) + (bn * c + (is_left ? ch : ch - c)) * h * w;
        T* dst = pv + static_cast<int64_t>(job) * h * w;
        for (int64_t y = 0; y < h; ++y)
          for (int64_t x = 0; x < w; ++x) {
            dst[y * w + x] = x < d ? T(0) : src[y * w + (is_left ? x : x - d)];
          }
      }
    });
  });
  const Shape fshape = left.shape();
  RecordOp(op, {left, right}, &vol, [=](const Tensor& g) {
    Tensor gl = Tensor::Zeros(fshape, g.dtype()), gr = Tensor::Zeros(fshape, g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      T* ol = gl.data<T>();
      T* orr = gr.data<T>();
      ParallelFor(0, detail::ToInt(n * c, op), 1, [&](int b, int e) {
        for (int job = b; job < e; ++job) {
          const int64_t bn = job / c, ch = job % c;
          for (int64_t d = 0; d < dn; ++d) {
            const T* gvl = pg + ((bn * 2 * c + ch) * dn + d) * h * w;
            const T* gvr = pg + ((bn * 2 * c + c + ch) * dn + d) * h * w;
            for (int64_t y = 0; y < h; ++y)
              for (int64_t x = d; x < w; ++x) {
                ol[job * h * w + y * w + x] += gvl[y * w + x];
                orr[job * h * w + y * w + x - d] += gvr[y * w + x];
              }
          }
        }
      });
    });
    return std::vector<Tensor>{gl, gr};
  });
  return vol;
}

Tensor GroupCorrelationVolume(const Tensor& left, const Tensor& right, int num_disparities, int num_groups) {
  const char* op = "GroupCorrelationVolume";
  CheckPair(op, left, right, num_disparities);
  const int64_t n = left.shape()[0], c = left.shape()[1], h = left.shape()[2], w = left.shape()[3];
  if (num_groups < 1 || c % num_groups != 0) {
    throw InvalidArgument(std::string(op) + ": num_groups = " + std::to_string(num_groups) + " must divide the " +
                          std::to_string(c) + " channels of " + ShapeString(left.shape()));
  }
  const int64_t dn = num_disparities, gn = num_groups, cpg = c / gn;
  const double inv = 1.0 / static_cast<double>(cpg);
  Tensor vol = Tensor::Empty({n, gn, dn, h, w}, left.dtype());
  DispatchFloat(left.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pl = left.data<T>();
    const T* pr = right.data<T>();
    T* pv = vol.data<T>();
    ParallelFor(0, detail::ToInt(n * gn * dn, op), 1, [&](int b, int e) {
      for (int job = b; job < e; ++job) {
        const int64_t d = job % dn, grp = (job / dn) % gn, bn = job / (dn * gn);
        T* dst = pv + static_cast<int64_t>(job) * h * w;
        for (int64_t i = 0; i < h * w; ++i) dst[i] = T(0);
        for (int64_t k = 0; k < cpg; ++k) {
          const T* l = pl + (bn * c + grp * cpg + k) * h * w;
          const T* r = pr + (bn * c + grp * cpg + k) * h * w;
          for (int64_t y = 0; y < h; ++y)
            for (int64_t x = d; x < w; ++x) dst[y * w + x] += l[y * w + x] * r[y * w + x - d];
        }
        for (int64_t i = 0; i < h * w; ++i) dst[i] = static_cast<T>(dst[i] * inv);
      }
    });
  });
  const Tensor ls = left.Detach(), rs = right.Detach();
  const bool need_l = left.requires_grad(), need_r = right.requires_grad();
  RecordOp(op, {left, right}, &vol, [=](const Tensor& g) {
    Tensor gl = need_l ? Tensor::Zeros(ls.shape(), g.dtype()) : Tensor();
    Tensor gr = need_r ? Tensor::Zeros(rs.shape(), g.dtype()) : Tensor();
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* pl = ls.data<T>();
      const T* pr = rs.data<T>();
      T* ogl = need_l ? gl.data<T>() : nullptr;
      T* ogr = need_r ? gr.data<T>() : nullptr;
      ParallelFor(0, detail::ToInt(n * c, op), 1, [&](int b, int e) {
        for (int job = b; job < e; ++job) {
          const int64_t bn = job / c, ch = job % c, grp = ch / cpg;
          const T* l = pl + static_cast<int64_t>(job) * h * w;
          const T* r = pr + static_cast<int64_t>(job) * h * w;
          for (int64_t d = 0; d < dn; ++d) {
            const T* gv = pg + ((bn * gn + grp) * dn + d) * h * w;
            for (int64_t y = 0; y < h; ++y)
              for (int64_t x = d; x < w; ++x) {
                const T gs = static_cast<T>(gv[y * w + x] * inv);
                if (ogl) ogl[job * h * w + y * w + x] += gs * r[y * w + x - d];
                if (ogr) ogr[job * h * w + y * w + x - d] += gs * l[y * w + x];
              }
          }
        }
      });
    });
    return std::vector<Tensor>{gl, gr};
  });
  return vol;
}

namespace {
// out[n, j, y, x] = <f(:, y, x), f(:, y + dy_j, x + dx_j)> (zero outside) for the LSP offsets.
Tensor NeighbourDot(const Tensor& f, int kernel, int dilation) {
  const char* op = "LspAffinity";
  const int64_t n = f.shape()[0], c = f.shape()[1], h = f.shape()[2], w = f.shape()[3];
  std::vector<std::pair<int64_t, int64_t>> offsets;
  const int r = kernel / 2;
  for (int i = 0; i < kernel; ++i)
    for (int j = 0; j < kernel; ++j)
      if (i != r || j != r) offsets.push_back({static_cast<int64_t>(i - r) * dilation, static_cast<int64_t>(j - r) * dilation});
  const int64_t k = static_cast<int64_t>(offsets.size());
  Tensor out = Tensor::Zeros({n, k, h, w}, f.dtype());
  DispatchFloat(f.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pf = f.data<T>();
    T* po = out.data<T>();
    ParallelFor(0, detail::ToInt(n * k, op), 1, [&](int b, int e) {
      for (int job = b; job < e; ++job) {
        const int64_t bn = job / k;
        const auto [dy, dx] = offsets[job % k];
        T* dst = po + static_cast<int64_t>(job) * h * w;
        for (int64_t ch = 0; ch < c; ++ch) {
          const T* p = pf + (bn * c + ch) * h * w;
          for (int64_t y = std::max<int64_t>(0, -dy); y < std::min(h, h - dy); ++y)
            for (int64_t x = std::max<int64_t>(0, -dx); x < std::min(w, w - dx); ++x)
              dst[y * w + x] += p[y * w + x] * p[(y + dy) * w + x + dx];
        }
      }
    });
  });
  const Tensor fs = f.Detach();
  RecordOp(op, {f}, &out, [=](const Tensor& g) {
    // d out_j(p) / d f(p) = f(p + o_j) and d out_j(p) / d f(p + o_j) = f(p): gather both terms
    // per input pixel so that each (n, c) plane is written by one chunk only.
    Tensor gf = Tensor::Zeros(fs.shape(), g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* pf = fs.data<T>();
      T* o = gf.data<T>();
      ParallelFor(0, detail::ToInt(n * c, op), 1, [&](int b, int e) {
        for (int job = b; job < e; ++job) {
          const int64_t bn = job / c;
          const T* p = pf + static_cast<int64_t>(job) * h * w;
          T* q = o + static_cast<int64_t>(job) * h * w;
          for (int64_t j = 0; j < k; ++j) {
            const auto [dy, dx] = offsets[j];
            const T* gj = pg + (bn * k + j) * h * w;
            for (int64_t y = std::max<int64_t>(0, -dy); y < std::min(h, h - dy); ++y)
              for (int64_t x = std::max<int64_t>(0, -dx); x < std::min(w, w - dx); ++x) {
                const int64_t a = y * w + x, nb = (y + dy) * w + x + dx;
                q[a] += gj[a] * p[nb];
                q[nb] += gj[a] * p[a];
              }
          }
        }
      });
    });
    return std::vector<Tensor>{gf};
  });
  return out;
}
}  // namespace

Tensor LspAffinity(const Tensor& x, int kernel, int dilation) {
  const char* op = "LspAffinity";
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckDim(x, 4, op, "input");
  if (kernel < 3 || kernel % 2 == 0 || dilation < 1) {
    throw InvalidArgument(std::string(op) + ": kernel = " + std::to_string(kernel) + ", dilation = " +
                          std::to_string(dilation) + " (expected an odd kernel >= 3 and dilation >= 1)");
  }
  return NeighbourDot(L2NormalizeChannels(x), kernel, dilation);
}

}  // namespace stereo::nn
