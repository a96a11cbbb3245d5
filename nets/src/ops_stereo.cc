// Stereo-specific fused ops: concatenation and group-wise correlation cost volumes, and LSP
// neighbour affinities. All are computed directly from the feature maps (no per-disparity copies).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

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

// Concatenation volume: each (batch, channel, disparity) plane is a row-wise copy of the left
// plane or of the right plane shifted by d, with the first d columns zero. Backward sums the
// d-shifted rows back, one chunk per (batch, channel) so every gradient row has one writer.
Tensor ConcatCostVolume(const Tensor& left, const Tensor& right, int num_disparities) {
  const char* op = "ConcatCostVolume";
  CheckPair(op, left, right, num_disparities);
  const int64_t n = left.shape()[0], c = left.shape()[1], h = left.shape()[2], w = left.shape()[3];
  const int64_t dn = num_disparities;
  Tensor vol = Tensor::Empty({n, 2 * c, dn, h, w}, left.dtype());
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
        const int64_t valid = std::max<int64_t>(w - d, 0), zeros = std::min(d, w);
        for (int64_t y = 0; y < h; ++y) {
          T* drow = dst + y * w;
          const T* srow = src + y * w + (is_left ? zeros : 0);
          std::fill(drow, drow + zeros, T(0));
          std::memcpy(drow + zeros, srow, static_cast<size_t>(valid) * sizeof(T));
        }
      }
    });
  });
  const Shape fshape = left.shape();
  const bool need_l = left.requires_grad(), need_r = right.requires_grad();
  RecordOp(op, {left, right}, &vol, [=](const Tensor& g) {
    Tensor gl = need_l ? Tensor::Empty(fshape, g.dtype()) : Tensor();
    Tensor gr = need_r ? Tensor::Empty(fshape, g.dtype()) : Tensor();
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      T* ol = need_l ? gl.data<T>() : nullptr;
      T* orr = need_r ? gr.data<T>() : nullptr;
      ParallelFor(0, detail::ToInt(n * c * 2, op), 1, [&](int b, int e) {
        for (int job = b; job < e; ++job) {
          const int64_t bn = job / (2 * c), ch = (job / 2) % c;
          const bool is_left = job % 2 == 0;
          T* dst = is_left ? ol : orr;
          if (dst == nullptr) continue;
          dst += (bn * c + ch) * h * w;
          const T* gv = pg + ((bn * 2 * c + (is_left ? ch : c + ch)) * dn) * h * w;
          std::fill(dst, dst + h * w, T(0));
          for (int64_t d = 0; d < std::min(dn, w); ++d) {
            const T* gd = gv + d * h * w;
            for (int64_t y = 0; y < h; ++y) {
              const T* grow = gd + y * w + d;
              T* drow = dst + y * w + (is_left ? d : 0);
              for (int64_t x = 0; x < w - d; ++x) drow[x] += grow[x];
            }
          }
        }
      });
    });
    return std::vector<Tensor>{gl, gr};
  });
  return vol;
}

// Group-wise correlation: one chunk per (batch, group, image row) computes that row for every
// disparity, the channel loop outside a contiguous shifted column loop. Backward: one chunk per
// (batch, group, row) writes the left and right gradient rows of the group's channels.
Tensor GroupCorrelationVolume(const Tensor& left, const Tensor& right, int num_disparities, int num_groups) {
  const char* op = "GroupCorrelationVolume";
  CheckPair(op, left, right, num_disparities);
  const int64_t n = left.shape()[0], c = left.shape()[1], h = left.shape()[2], w = left.shape()[3];
  if (num_groups < 1 || c % num_groups != 0) {
    throw InvalidArgument(std::string(op) + ": num_groups = " + std::to_string(num_groups) + " must divide the " +
                          std::to_string(c) + " channels of " + ShapeString(left.shape()));
  }
  const int64_t dn = num_disparities, gn = num_groups, cpg = c / gn, plane = h * w;
  const double inv = 1.0 / static_cast<double>(cpg);
  Tensor vol = Tensor::Empty({n, gn, dn, h, w}, left.dtype());
  const int jobs = detail::ToInt(n * gn * h, op);
  DispatchFloat(left.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* pl = left.data<T>();
    const T* pr = right.data<T>();
    T* pv = vol.data<T>();
    const T scale = static_cast<T>(inv);
    ParallelFor(0, jobs, 4, [&](int b, int e) {
      std::vector<T> acc(static_cast<size_t>(w));
      for (int job = b; job < e; ++job) {
        const int64_t y = job % h, grp = (job / h) % gn, bn = job / (h * gn);
        const T* l = pl + (bn * c + grp * cpg) * plane + y * w;
        const T* r = pr + (bn * c + grp * cpg) * plane + y * w;
        T* out = pv + ((bn * gn + grp) * dn) * plane + y * w;
        for (int64_t d = 0; d < dn; ++d) {
          T* orow = out + d * plane;
          if (d >= w) {
            std::fill(orow, orow + w, T(0));
            continue;
          }
          std::fill(acc.begin(), acc.end(), T(0));
          for (int64_t kk = 0; kk < cpg; ++kk) {
            const T* lk = l + kk * plane + d;
            const T* rk = r + kk * plane;
            T* a = acc.data();
            for (int64_t x = 0; x < w - d; ++x) a[x] += lk[x] * rk[x];
          }
          std::fill(orow, orow + d, T(0));
          for (int64_t x = 0; x < w - d; ++x) orow[d + x] = acc[x] * scale;
        }
      }
    });
  });
  const Tensor ls = left.Detach(), rs = right.Detach();
  const bool need_l = left.requires_grad(), need_r = right.requires_grad();
  RecordOp(op, {left, right}, &vol, [=](const Tensor& g) {
    Tensor gl = need_l ? Tensor::Empty(ls.shape(), g.dtype()) : Tensor();
    Tensor gr = need_r ? Tensor::Empty(rs.shape(), g.dtype()) : Tensor();
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* pl = ls.data<T>();
      const T* pr = rs.data<T>();
      T* ogl = need_l ? gl.data<T>() : nullptr;
      T* ogr = need_r ? gr.data<T>() : nullptr;
      const T scale = static_cast<T>(inv);
      ParallelFor(0, jobs, 4, [&](int b, int e) {
        std::vector<T> gs(static_cast<size_t>(dn * w));
        for (int job = b; job < e; ++job) {
          const int64_t y = job % h, grp = (job / h) % gn, bn = job / (h * gn);
          const T* gv = pg + ((bn * gn + grp) * dn) * plane + y * w;
          // The scaled gradient rows of this (group, row), one per disparity.
          for (int64_t d = 0; d < dn; ++d) {
            const T* grow = gv + d * plane;
            T* srow = gs.data() + d * w;
            for (int64_t x = 0; x < w; ++x) srow[x] = grow[x] * scale;
          }
          for (int64_t kk = 0; kk < cpg; ++kk) {
            const int64_t off = (bn * c + grp * cpg + kk) * plane + y * w;
            const T* l = pl + off;
            const T* r = pr + off;
            if (ogl) {
              T* o = ogl + off;
              std::fill(o, o + w, T(0));
              for (int64_t d = 0; d < std::min(dn, w); ++d) {
                const T* srow = gs.data() + d * w + d;
                T* od = o + d;
                for (int64_t x = 0; x < w - d; ++x) od[x] += srow[x] * r[x];
              }
            }
            if (ogr) {
              T* o = ogr + off;
              std::fill(o, o + w, T(0));
              for (int64_t d = 0; d < std::min(dn, w); ++d) {
                const T* srow = gs.data() + d * w + d;
                const T* ld = l + d;
                for (int64_t x = 0; x < w - d; ++x) o[x] += srow[x] * ld[x];
              }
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
struct Offset {
  int64_t dy, dx;
};

// The LSP neighbour offsets: dilation * (i - r, j - r) in row-major order without the centre.
std::vector<Offset> LspOffsets(int kernel, int dilation) {
  std::vector<Offset> offsets;
  const int r = kernel / 2;
  for (int i = 0; i < kernel; ++i)
    for (int j = 0; j < kernel; ++j)
      if (i != r || j != r) offsets.push_back({int64_t{i - r} * dilation, int64_t{j - r} * dilation});
  return offsets;
}

// Columns x of a row for which x + dx lies inside [0, w).
inline int64_t ColBegin(int64_t dx) { return dx < 0 ? -dx : 0; }
inline int64_t ColEnd(int64_t w, int64_t dx) { return dx > 0 ? w - dx : w; }
}  // namespace

// Fused LSP, one parallel pass each way. With r = max(||f||, eps) per pixel,
//   out_j(p) = <f(p), f(p + o_j)> / (r(p) r(p + o_j)),
// so no normalised copy of the features is made: each image row (the parallel unit) computes the
// norms of the rows it touches, then its k dot products with the channel loop outside contiguous
// column loops. The backward gathers both terms of every pixel (its own offsets and the pixels
// that use it as a neighbour) from the saved features and norms, and applies the normalisation's
// Jacobian gf = (gn - n <n, gn>) / r in the same row pass. Every output and gradient element is
// written by one chunk only.
Tensor LspAffinity(const Tensor& x, int kernel, int dilation) {
  const char* op = "LspAffinity";
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckDim(x, 4, op, "input");
  if (kernel < 3 || kernel % 2 == 0 || dilation < 1) {
    throw InvalidArgument(std::string(op) + ": kernel = " + std::to_string(kernel) + ", dilation = " +
                          std::to_string(dilation) + " (expected an odd kernel >= 3 and dilation >= 1)");
  }
  constexpr double kEps = 1e-12;  // as L2NormalizeChannels / F.normalize
  const int64_t n = x.shape()[0], c = x.shape()[1], h = x.shape()[2], w = x.shape()[3];
  const std::vector<Offset> offsets = LspOffsets(kernel, dilation);
  const int64_t k = static_cast<int64_t>(offsets.size());
  const int64_t plane = h * w, radius = kernel / 2;
  Tensor norms = Tensor::Empty({n, h, w}, x.dtype());
  Tensor out = Tensor::Empty({n, k, h, w}, x.dtype());
  const int rows = detail::ToInt(n * h, op);
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* pr = norms.data<T>();
    T* po = out.data<T>();
    ParallelFor(0, rows, 1, [&](int b, int e) {
      // Norms of the kernel rows y + dilation * (i - radius); row i = radius is y itself.
      std::vector<T> rn(static_cast<size_t>(kernel * w)), acc(static_cast<size_t>(k * w));
      for (int row = b; row < e; ++row) {
        const int64_t bn = row / h, y = row % h;
        const T* fb = px + bn * c * plane;
        for (int64_t i = 0; i < kernel; ++i) {
          const int64_t yy = y + (i - radius) * dilation;
          if (yy < 0 || yy >= h) continue;
          T* r = rn.data() + i * w;
          std::fill(r, r + w, T(0));
          for (int64_t ch = 0; ch < c; ++ch) {
            const T* v = fb + ch * plane + yy * w;
            for (int64_t q = 0; q < w; ++q) r[q] += v[q] * v[q];
          }
          for (int64_t q = 0; q < w; ++q) r[q] = std::max(std::sqrt(r[q]), static_cast<T>(kEps));
        }
        const T* rp = rn.data() + radius * w;
        std::copy(rp, rp + w, pr + bn * plane + y * w);
        std::fill(acc.begin(), acc.end(), T(0));
        for (int64_t ch = 0; ch < c; ++ch) {
          const T* centre = fb + ch * plane + y * w;
          for (int64_t j = 0; j < k; ++j) {
            const auto [dy, dx] = offsets[j];
            if (y + dy < 0 || y + dy >= h) continue;
            const T* nbr = centre + dy * w + dx;
            T* a = acc.data() + j * w;
            for (int64_t q = ColBegin(dx), end = ColEnd(w, dx); q < end; ++q) a[q] += centre[q] * nbr[q];
          }
        }
        for (int64_t j = 0; j < k; ++j) {
          const auto [dy, dx] = offsets[j];
          T* orow = po + (bn * k + j) * plane + y * w;
          std::fill(orow, orow + w, T(0));
          if (y + dy < 0 || y + dy >= h) continue;
          const T* a = acc.data() + j * w;
          const T* rq = rn.data() + (dy / dilation + radius) * w + dx;
          for (int64_t q = ColBegin(dx), end = ColEnd(w, dx); q < end; ++q) orow[q] = a[q] / (rp[q] * rq[q]);
        }
      }
    });
  });
  const Tensor xs = x.Detach(), rs = norms;
  RecordOp(op, {x}, &out, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(xs.shape(), g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* px = xs.data<T>();
      const T* pr = rs.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, rows, 1, [&](int b, int e) {
        // t[j] / t[k + j]: the two gradient terms' per-column weights g / r(other pixel).
        std::vector<T> gn(static_cast<size_t>(c * w)), t(static_cast<size_t>(2 * k * w)), dot(static_cast<size_t>(w));
        for (int row = b; row < e; ++row) {
          const int64_t bn = row / h, y = row % h;
          const T* fb = px + bn * c * plane;
          const T* gb = pg + bn * k * plane;
          const T* rb = pr + bn * plane;
          std::vector<bool> use(static_cast<size_t>(2 * k), false);
          for (int64_t j = 0; j < k; ++j) {
            const auto [dy, dx] = offsets[j];
            // d out_j(p) / d n(p) = n(p + o_j), for p in this row: weight g_j(p) / r(p + o_j).
            if (y + dy >= 0 && y + dy < h) {
              use[j] = true;
              const T* gj = gb + j * plane + y * w;
              const T* rq = rb + (y + dy) * w + dx;
              T* tj = t.data() + j * w;
              for (int64_t q = ColBegin(dx), end = ColEnd(w, dx); q < end; ++q) tj[q] = gj[q] / rq[q];
            }
            // d out_j(s) / d n(p) = n(s) for s = p - o_j: weight g_j(s) / r(s).
            if (y - dy >= 0 && y - dy < h) {
              use[k + j] = true;
              const T* gj = gb + j * plane + (y - dy) * w - dx;
              const T* rq = rb + (y - dy) * w - dx;
              T* tj = t.data() + (k + j) * w;
              for (int64_t q = ColBegin(-dx), end = ColEnd(w, -dx); q < end; ++q) tj[q] = gj[q] / rq[q];
            }
          }
          std::fill(gn.begin(), gn.end(), T(0));
          for (int64_t ch = 0; ch < c; ++ch) {
            const T* fc = fb + ch * plane;
            T* acc = gn.data() + ch * w;
            for (int64_t j = 0; j < k; ++j) {
              const auto [dy, dx] = offsets[j];
              if (use[j]) {
                const T* tj = t.data() + j * w;
                const T* nbr = fc + (y + dy) * w + dx;
                for (int64_t q = ColBegin(dx), end = ColEnd(w, dx); q < end; ++q) acc[q] += tj[q] * nbr[q];
              }
              if (use[k + j]) {
                const T* tj = t.data() + (k + j) * w;
                const T* src = fc + (y - dy) * w - dx;
                for (int64_t q = ColBegin(-dx), end = ColEnd(w, -dx); q < end; ++q) acc[q] += tj[q] * src[q];
              }
            }
          }
          // gn = d loss / d n(p). Through n = f / r:
          // gf = (gn - n <n, gn>) / r = (gn - f <f, gn> / r^2) / r, or gn / eps where r was clamped.
          const T* rp = rb + y * w;
          std::fill(dot.begin(), dot.end(), T(0));
          for (int64_t ch = 0; ch < c; ++ch) {
            const T* fr = fb + ch * plane + y * w;
            const T* acc = gn.data() + ch * w;
            for (int64_t q = 0; q < w; ++q) dot[q] += fr[q] * acc[q];
          }
          for (int64_t q = 0; q < w; ++q) dot[q] = rp[q] <= static_cast<T>(kEps) ? T(0) : dot[q] / (rp[q] * rp[q]);
          for (int64_t ch = 0; ch < c; ++ch) {
            const T* fr = fb + ch * plane + y * w;
            const T* acc = gn.data() + ch * w;
            T* gr = o + bn * c * plane + ch * plane + y * w;
            for (int64_t q = 0; q < w; ++q) gr[q] = (acc[q] - fr[q] * dot[q]) / rp[q];
          }
        }
      });
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace stereo::nn
