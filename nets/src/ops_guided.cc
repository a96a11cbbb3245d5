// GA-Net's guided aggregation ops: SGA (four-direction semi-global recursion), LGA (5x5x3 local
// filtering) and L1 normalisation, each with its backward rule. Semantics: ops_guided.h.
//
// SGA works on one (n, c) volume slice per job: the slice is transposed to pixel-major order
// (p = y * W + x, then d contiguous), so every recursion step is a loop over the D disparities of
// one pixel with its predecessor's vector, whatever the direction. The four directions start from
// the original cost; the winner of the element-wise max is kept per element (one byte) for the
// backward pass, which recomputes each direction's recursion and sweeps it in reverse.
#include "stereo/nn/ops_guided.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "op_util.h"
#include "stereo/nn/autograd.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;

constexpr int kDirections = 4;  // down, up, right, left (the official order)
constexpr int kTaps = 5;        // w0 .. w4

// Pixel index of step t of scan line l for direction r on an h x w grid.
struct ScanGeometry {
  int64_t h, w;
  int64_t Lines(int r) const { return r < 2 ? w : h; }
  int64_t Length(int r) const { return r < 2 ? h : w; }
  int64_t Pixel(int r, int64_t l, int64_t t) const {
    switch (r) {
      case 0: return t * w + l;
      case 1: return (h - 1 - t) * w + l;
      case 2: return l * w + t;
      default: return l * w + (w - 1 - t);
    }
  }
};

// First index of the largest element (strict '<' scan, as the kernel's MaxDepth).
template <typename T>
int64_t FirstArgmax(const T* a, int64_t dn) {
  int64_t k = 0;
  for (int64_t d = 1; d < dn; ++d) {
    if (a[k] < a[d]) k = d;
  }
  return k;
}

// One recursion step; terms are summed in the kernel's order (w0, w1, w2, w3, w4).
template <typename T>
void SgaStep(const T* c, const T* aq, T m, const T* wt, T* a, int64_t dn) {
  const T w0 = wt[0], w1 = wt[1], w2 = wt[2], w3 = wt[3], w4 = wt[4];
  if (dn == 1) {
    a[0] = c[0] * w0 + aq[0] * w1 + c[0] * w2 + c[0] * w3 + m * w4;
    return;
  }
  a[0] = c[0] * w0 + aq[0] * w1 + c[0] * w2 + aq[1] * w3 + m * w4;
  for (int64_t d = 1; d < dn - 1; ++d) {
    a[d] = c[d] * w0 + aq[d] * w1 + aq[d - 1] * w2 + aq[d + 1] * w3 + m * w4;
  }
  a[dn - 1] = c[dn - 1] * w0 + aq[dn - 1] * w1 + aq[dn - 2] * w2 + c[dn - 1] * w3 + m * w4;
}

// The first pixel of a scan line: every tap reads the cost itself.
template <typename T>
void SgaFirst(const T* c, const T* wt, T* a, int64_t dn) {
  const T w0 = wt[0], w1 = wt[1], w2 = wt[2], w3 = wt[3], w4 = wt[4];
  for (int64_t d = 0; d < dn; ++d) a[d] = c[d] * w0 + c[d] * w1 + c[d] * w2 + c[d] * w3 + c[d] * w4;
}

// A_r over the whole slice (pixel-major), with each pixel's first argmax in k.
template <typename T>
void SgaDirection(const ScanGeometry& g, int r, int64_t dn, const T* cp, const T* wr, T* a, int64_t* k) {
  for (int64_t l = 0; l < g.Lines(r); ++l) {
    int64_t q = -1;
    for (int64_t t = 0; t < g.Length(r); ++t) {
      const int64_t p = g.Pixel(r, l, t);
      if (q < 0) {
        SgaFirst(cp + p * dn, wr + p * kTaps, a + p * dn, dn);
      } else {
        const T* aq = a + q * dn;
        SgaStep(cp + p * dn, aq, aq[k[q]], wr + p * kTaps, a + p * dn, dn);
      }
      k[p] = FirstArgmax(a + p * dn, dn);
      q = p;
    }
  }
}

// Copies one (n, c) slice between the volume layout [d][p] and the pixel-major layout [p][d].
template <typename T>
void ToPixelMajor(const T* src, int64_t dn, int64_t np, T* dst) {
  for (int64_t d = 0; d < dn; ++d) {
    const T* s = src + d * np;
    for (int64_t p = 0; p < np; ++p) dst[p * dn + d] = s[p];
  }
}
template <typename T>
void FromPixelMajor(const T* src, int64_t dn, int64_t np, T* dst) {
  for (int64_t d = 0; d < dn; ++d) {
    T* o = dst + d * np;
    for (int64_t p = 0; p < np; ++p) o[p] = src[p * dn + d];
  }
}

// The five taps of direction r for volume channel c, pixel-major: wr[p * 5 + k].
template <typename T>
void GatherTaps(const T* weights_n, int64_t cn, int64_t c, int r, int64_t np, T* wr) {
  for (int k = 0; k < kTaps; ++k) {
    const T* s = weights_n + (r * kTaps * cn + c * kTaps + k) * np;
    for (int64_t p = 0; p < np; ++p) wr[p * kTaps + k] = s[p];
  }
}

struct SgaShape {
  int64_t n, c, d, h, w;
  int64_t Pixels() const { return h * w; }
};

template <typename T>
void SgaForwardKernel(const SgaShape& s, const T* x, const T* weights, T* out, uint8_t* mask) {
  const int64_t np = s.Pixels(), dn = s.d, slice = dn * np;
  const ScanGeometry geo{s.h, s.w};
  ParallelFor(0, detail::ToInt(s.n * s.c, "Sga"), 1, [&](int b, int e) {
    std::vector<T> cp(slice), a(slice), best(slice), wr(kTaps * np);
    std::vector<int64_t> k(np);
    std::vector<uint8_t> winner(slice);
    for (int job = b; job < e; ++job) {
      const int64_t bn = job / s.c, ch = job % s.c;
      ToPixelMajor(x + job * slice, dn, np, cp.data());
      const T* wn = weights + bn * kDirections * kTaps * s.c * np;
      for (int r = 0; r < kDirections; ++r) {
        GatherTaps(wn, s.c, ch, r, np, wr.data());
        SgaDirection(geo, r, dn, cp.data(), wr.data(), r == 0 ? best.data() : a.data(), k.data());
        if (r == 0) {
          std::fill(winner.begin(), winner.end(), uint8_t{0});
          continue;
        }
        for (int64_t i = 0; i < slice; ++i) {
          if (best[i] < a[i]) {
            best[i] = a[i];
            winner[i] = static_cast<uint8_t>(r);
          }
        }
      }
      FromPixelMajor(best.data(), dn, np, out + job * slice);
      if (mask != nullptr) std::copy(winner.begin(), winner.end(), mask + job * slice);
    }
  });
}

template <typename T>
void SgaBackwardKernel(const SgaShape& s, bool exact, const T* x, const T* weights, const uint8_t* mask,
                       const T* grad, T* gx, T* gw) {
  const int64_t np = s.Pixels(), dn = s.d, slice = dn * np;
  const ScanGeometry geo{s.h, s.w};
  ParallelFor(0, detail::ToInt(s.n * s.c, "Sga backward"), 1, [&](int b, int e) {
    std::vector<T> cp(slice), gp(slice), a(slice), tr(slice), dc(slice), wr(kTaps * np), dw(kTaps * np);
    std::vector<int64_t> k(np);
    for (int job = b; job < e; ++job) {
      const int64_t bn = job / s.c, ch = job % s.c;
      ToPixelMajor(x + job * slice, dn, np, cp.data());
      ToPixelMajor(grad + job * slice, dn, np, gp.data());
      const uint8_t* win = mask + job * slice;
      std::fill(dc.begin(), dc.end(), T(0));
      const T* wn = weights + bn * kDirections * kTaps * s.c * np;
      for (int r = 0; r < kDirections; ++r) {
        GatherTaps(wn, s.c, ch, r, np, wr.data());
        SgaDirection(geo, r, dn, cp.data(), wr.data(), a.data(), k.data());
        std::fill(dw.begin(), dw.end(), T(0));
        for (int64_t l = 0; l < geo.Lines(r); ++l) {
          const int64_t len = geo.Length(r);
          for (int64_t t = len - 1; t >= 0; --t) {
            const int64_t p = geo.Pixel(r, l, t);
            T* tp = tr.data() + p * dn;
            const T* gpp = gp.data() + p * dn;
            const uint8_t* wp = win + p * dn;
            for (int64_t d = 0; d < dn; ++d) tp[d] = wp[d] == r ? gpp[d] : T(0);
            // What the successor s passes back: its w1, w2, w3 and (to the argmax) w4 taps.
            if (t + 1 < len) {
              const int64_t sp = geo.Pixel(r, l, t + 1);
              const T* ts = tr.data() + sp * dn;
              const T* ws = wr.data() + sp * kTaps;
              const T s1 = ws[1], s2 = ws[2], s3 = ws[3];
              T total = 0;
              for (int64_t d = 0; d < dn; ++d) total += ts[d];
              for (int64_t d = 0; d < dn; ++d) tp[d] += s1 * ts[d];
              for (int64_t d = 0; d + 1 < dn; ++d) tp[d] += s2 * ts[d + 1];
              for (int64_t d = 1; d < dn; ++d) tp[d] += s3 * ts[d - 1];
              tp[k[p]] += ws[4] * total;
            }
            const T* wt = wr.data() + p * kTaps;
            const T* c = cp.data() + p * dn;
            T* dcp = dc.data() + p * dn;
            T* dwp = dw.data() + p * kTaps;
            T sum_tc = 0;
            for (int64_t d = 0; d < dn; ++d) sum_tc += tp[d] * c[d];
            if (t > 0 || !exact) {
              for (int64_t d = 0; d < dn; ++d) dcp[d] += tp[d] * wt[0];
              dcp[0] += tp[0] * wt[2];
              dcp[dn - 1] += tp[dn - 1] * wt[3];
              dwp[0] = sum_tc;
            }
            if (t > 0) {
              const T* aq = a.data() + geo.Pixel(r, l, t - 1) * dn;
              T s1 = 0, s2 = tp[0] * c[0], s3 = tp[dn - 1] * c[dn - 1], st = 0;
              for (int64_t d = 0; d < dn; ++d) s1 += tp[d] * aq[d];
              for (int64_t d = 1; d < dn; ++d) s2 += tp[d] * aq[d - 1];
              for (int64_t d = 0; d + 1 < dn; ++d) s3 += tp[d] * aq[d + 1];
              for (int64_t d = 0; d < dn; ++d) st += tp[d];
              dwp[1] = s1;
              dwp[2] = s2;
              dwp[3] = s3;
              dwp[4] = st * aq[k[geo.Pixel(r, l, t - 1)]];
            } else if (exact) {
              // A = (w0 + ... + w4) C: every tap sees the cost.
              for (int64_t d = 0; d < dn; ++d) {
                dcp[d] += tp[d] * wt[0] + tp[d] * wt[1] + tp[d] * wt[2] + tp[d] * wt[3] + tp[d] * wt[4];
              }
              for (int kk = 0; kk < kTaps; ++kk) dwp[kk] = sum_tc;
            }
          }
        }
        // Scatter this direction's tap gradients (each (r, c, k) plane has this job as its only writer).
        T* gwn = gw + bn * kDirections * kTaps * s.c * np;
        for (int kk = 0; kk < kTaps; ++kk) {
          T* o = gwn + (r * kTaps * s.c + ch * kTaps + kk) * np;
          for (int64_t p = 0; p < np; ++p) o[p] = dw[p * kTaps + kk];
        }
      }
      FromPixelMajor(dc.data(), dn, np, gx + job * slice);
    }
  });
}

}  // namespace

bool SgaOptions::IsValid(std::string* error) const {
  if (backward != SgaBackward::kExact && backward != SgaBackward::kOfficial) {
    if (error) *error = "SgaOptions.backward must be kExact or kOfficial";
    return false;
  }
  return true;
}

Tensor Sga(const Tensor& x, const Tensor& weights, const SgaOptions& options) {
  const char* op = "Sga";
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(std::string(op) + ": " + error);
  detail::CheckFloatTensor(x, op, "x");
  detail::CheckFloatTensor(weights, op, "weights");
  detail::CheckSameDType(x, weights, op);
  detail::CheckDim(x, 5, op, "x (N x C x D x H x W)");
  detail::CheckDim(weights, 4, op, "weights (N x 20C x H x W)");
  const SgaShape s{x.size(0), x.size(1), x.size(2), x.size(3), x.size(4)};
  const Shape expected{s.n, kDirections * kTaps * s.c, s.h, s.w};
  if (weights.shape() != expected) {
    throw InvalidArgument(std::string(op) + ": weights must be " + ShapeString(expected) + " (4 directions x 5 taps x " +
                          std::to_string(s.c) + " channels) for x " + ShapeString(x.shape()) + ", got " +
                          ShapeString(weights.shape()));
  }
  if (x.numel() == 0) throw InvalidArgument(std::string(op) + ": empty input " + ShapeString(x.shape()));
  const bool record = AnyRequiresGrad({x, weights});
  auto mask = record ? std::make_shared<std::vector<uint8_t>>(static_cast<size_t>(x.numel())) : nullptr;
  Tensor out = Tensor::Empty(x.shape(), x.dtype());
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    SgaForwardKernel<T>(s, x.data<T>(), weights.data<T>(), out.data<T>(), mask ? mask->data() : nullptr);
  });
  if (!record) return out;
  const Tensor xs = x.Detach(), ws = weights.Detach();
  const bool exact = options.backward == SgaBackward::kExact;
  const bool need_x = x.requires_grad(), need_w = weights.requires_grad();
  RecordOp(op, {x, weights}, &out, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(xs.shape(), g.dtype());
    Tensor gw = Tensor::Empty(ws.shape(), g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      SgaBackwardKernel<T>(s, exact, xs.data<T>(), ws.data<T>(), mask->data(), g.data<T>(), gx.data<T>(),
                           gw.data<T>());
    });
    return std::vector<Tensor>{need_x ? gx : Tensor(), need_w ? gw : Tensor()};
  });
  return out;
}

// --- LGA ---------------------------------------------------------------------------------------
namespace {
constexpr int kLgaTaps = 75;  // 3 disparities x 5 rows x 5 columns

struct LgaShape {
  int64_t n, d, h, w;
};

// Tap o = 25 (dd + 1) + 5 (i + 2) + (j + 2).
inline void LgaOffsets(int o, int* dd, int* i, int* j) {
  *dd = o / 25 - 1;
  *i = (o / 5) % 5 - 2;
  *j = o % 5 - 2;
}

template <typename T>
void LgaForwardKernel(const LgaShape& s, const T* x, const T* f, T* out) {
  const int64_t hw = s.h * s.w, w = s.w;
  ParallelFor(0, detail::ToInt(s.n * s.d * s.h, "Lga"), 8, [&](int b, int e) {
    for (int job = b; job < e; ++job) {
      const int64_t y = job % s.h, d = (job / s.h) % s.d, bn = job / (s.h * s.d);
      T* o = out + job * w;
      const T* ctr = x + job * w;
      std::fill(o, o + w, T(0));
      for (int tap = 0; tap < kLgaTaps; ++tap) {
        int dd, i, j;
        LgaOffsets(tap, &dd, &i, &j);
        const T* fr = f + (bn * kLgaTaps + tap) * hw + y * w;
        const int64_t sd = d + dd, sy = y + i;
        if (sd < 0 || sd >= s.d || sy < 0 || sy >= s.h) {
          for (int64_t xx = 0; xx < w; ++xx) o[xx] += fr[xx] * ctr[xx];
          continue;
        }
        const T* src = x + ((bn * s.d + sd) * s.h + sy) * w;
        const int64_t lo = std::clamp<int64_t>(-j, 0, w), hi = std::clamp<int64_t>(w - j, lo, w);
        for (int64_t xx = 0; xx < lo; ++xx) o[xx] += fr[xx] * ctr[xx];
        for (int64_t xx = lo; xx < hi; ++xx) o[xx] += fr[xx] * src[xx + j];
        for (int64_t xx = hi; xx < w; ++xx) o[xx] += fr[xx] * ctr[xx];
      }
    }
  });
}

// dF[o](y, x) = sum_d g(d, y, x) X~_o(d, y, x); one job per (n, y) writes row y of all 75 planes.
template <typename T>
void LgaFilterBackward(const LgaShape& s, const T* x, const T* g, T* gf) {
  const int64_t hw = s.h * s.w, w = s.w;
  ParallelFor(0, detail::ToInt(s.n * s.h, "Lga backward"), 1, [&](int b, int e) {
    for (int job = b; job < e; ++job) {
      const int64_t y = job % s.h, bn = job / s.h;
      for (int tap = 0; tap < kLgaTaps; ++tap) {
        int dd, i, j;
        LgaOffsets(tap, &dd, &i, &j);
        T* o = gf + (bn * kLgaTaps + tap) * hw + y * w;
        std::fill(o, o + w, T(0));
        const int64_t sy = y + i;
        const int64_t lo = std::clamp<int64_t>(-j, 0, w), hi = std::clamp<int64_t>(w - j, lo, w);
        for (int64_t d = 0; d < s.d; ++d) {
          const T* gr = g + ((bn * s.d + d) * s.h + y) * w;
          const T* ctr = x + ((bn * s.d + d) * s.h + y) * w;
          const int64_t sd = d + dd;
          if (sd < 0 || sd >= s.d || sy < 0 || sy >= s.h) {
            for (int64_t xx = 0; xx < w; ++xx) o[xx] += gr[xx] * ctr[xx];
            continue;
          }
          const T* src = x + ((bn * s.d + sd) * s.h + sy) * w;
          for (int64_t xx = 0; xx < lo; ++xx) o[xx] += gr[xx] * ctr[xx];
          for (int64_t xx = lo; xx < hi; ++xx) o[xx] += gr[xx] * src[xx + j];
          for (int64_t xx = hi; xx < w; ++xx) o[xx] += gr[xx] * ctr[xx];
        }
      }
    }
  });
}

// dX(q) = sum_o [q - o in range] g(q - o) F_o(q - o) + sum_o [q + o out of range] g(q) F_o(q),
// gathered per (n, d, y) row of dX.
template <typename T>
void LgaDataBackward(const LgaShape& s, const T* f, const T* g, T* gx) {
  const int64_t hw = s.h * s.w, w = s.w;
  ParallelFor(0, detail::ToInt(s.n * s.d * s.h, "Lga backward"), 8, [&](int b, int e) {
    for (int job = b; job < e; ++job) {
      const int64_t y = job % s.h, d = (job / s.h) % s.d, bn = job / (s.h * s.d);
      T* o = gx + job * w;
      const T* gc = g + job * w;
      std::fill(o, o + w, T(0));
      for (int tap = 0; tap < kLgaTaps; ++tap) {
        int dd, i, j;
        LgaOffsets(tap, &dd, &i, &j);
        const T* fc = f + (bn * kLgaTaps + tap) * hw + y * w;
        // This pixel as the shifted neighbour of p = q - o.
        const int64_t pd = d - dd, py = y - i;
        if (pd >= 0 && pd < s.d && py >= 0 && py < s.h) {
          const T* gp = g + ((bn * s.d + pd) * s.h + py) * w;
          const T* fp = f + (bn * kLgaTaps + tap) * hw + py * w;
          const int64_t lo = std::clamp<int64_t>(j, 0, w), hi = std::clamp<int64_t>(w + j, lo, w);
          for (int64_t xx = lo; xx < hi; ++xx) o[xx] += gp[xx - j] * fp[xx - j];
        }
        // This pixel as the centre that replaces an out-of-range neighbour.
        const int64_t sd = d + dd, sy = y + i;
        if (sd < 0 || sd >= s.d || sy < 0 || sy >= s.h) {
          for (int64_t xx = 0; xx < w; ++xx) o[xx] += gc[xx] * fc[xx];
        } else {
          const int64_t lo = std::clamp<int64_t>(-j, 0, w), hi = std::clamp<int64_t>(w - j, lo, w);
          for (int64_t xx = 0; xx < lo; ++xx) o[xx] += gc[xx] * fc[xx];
          for (int64_t xx = hi; xx < w; ++xx) o[xx] += gc[xx] * fc[xx];
        }
      }
    }
  });
}
}  // namespace

Tensor Lga(const Tensor& x, const Tensor& filters) {
  const char* op = "Lga";
  detail::CheckFloatTensor(x, op, "x");
  detail::CheckFloatTensor(filters, op, "filters");
  detail::CheckSameDType(x, filters, op);
  detail::CheckDim(x, 4, op, "x (N x D x H x W)");
  detail::CheckDim(filters, 4, op, "filters (N x 75 x H x W)");
  const LgaShape s{x.size(0), x.size(1), x.size(2), x.size(3)};
  const Shape expected{s.n, kLgaTaps, s.h, s.w};
  if (filters.shape() != expected) {
    throw InvalidArgument(std::string(op) + ": filters must be " + ShapeString(expected) + " for x " +
                          ShapeString(x.shape()) + ", got " + ShapeString(filters.shape()));
  }
  if (x.numel() == 0) throw InvalidArgument(std::string(op) + ": empty input " + ShapeString(x.shape()));
  Tensor out = Tensor::Empty(x.shape(), x.dtype());
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    LgaForwardKernel<T>(s, x.data<T>(), filters.data<T>(), out.data<T>());
  });
  const Tensor xs = x.Detach(), fs = filters.Detach();
  const bool need_x = x.requires_grad(), need_f = filters.requires_grad();
  RecordOp(op, {x, filters}, &out, [=](const Tensor& g) {
    Tensor gx = need_x ? Tensor::Empty(xs.shape(), g.dtype()) : Tensor();
    Tensor gf = need_f ? Tensor::Empty(fs.shape(), g.dtype()) : Tensor();
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      if (need_x) LgaDataBackward<T>(s, fs.data<T>(), g.data<T>(), gx.data<T>());
      if (need_f) LgaFilterBackward<T>(s, xs.data<T>(), g.data<T>(), gf.data<T>());
    });
    return std::vector<Tensor>{gx, gf};
  });
  return out;
}

// --- L1 normalisation --------------------------------------------------------------------------
Tensor L1Normalize(const Tensor& x, int dim, double eps) {
  const char* op = "L1Normalize";
  detail::CheckFloatTensor(x, op, "x");
  if (!(eps > 0.0)) throw InvalidArgument(std::string(op) + ": eps must be > 0, got " + std::to_string(eps));
  const int axis = detail::NormalizeDim(dim, x.dim(), op);
  const detail::DimSplit sp = detail::SplitAt(x.shape(), axis);
  Tensor out = Tensor::Empty(x.shape(), x.dtype());
  // Denominators max(sum |x|, eps), one per (outer, inner) position.
  Tensor den = Tensor::Empty({sp.outer, sp.inner}, x.dtype());
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    const T* px = x.data<T>();
    T* po = out.data<T>();
    T* pd = den.data<T>();
    ParallelFor(0, detail::ToInt(sp.outer, op), 1, [&](int b, int e) {
      for (int o = b; o < e; ++o) {
        T* dn = pd + o * sp.inner;
        std::fill(dn, dn + sp.inner, T(0));
        for (int64_t k = 0; k < sp.size; ++k) {
          const T* r = px + (o * sp.size + k) * sp.inner;
          for (int64_t i = 0; i < sp.inner; ++i) dn[i] += std::fabs(r[i]);
        }
        for (int64_t i = 0; i < sp.inner; ++i) dn[i] = std::max(dn[i], static_cast<T>(eps));
        for (int64_t k = 0; k < sp.size; ++k) {
          const T* r = px + (o * sp.size + k) * sp.inner;
          T* w = po + (o * sp.size + k) * sp.inner;
          for (int64_t i = 0; i < sp.inner; ++i) w[i] = r[i] / dn[i];
        }
      }
    });
  });
  const Tensor xs = x.Detach();
  RecordOp(op, {x}, &out, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(xs.shape(), g.dtype());
    DispatchFloat(g.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      const T* px = xs.data<T>();
      const T* pg = g.data<T>();
      const T* pd = den.data<T>();
      T* po = gx.data<T>();
      const T teps = static_cast<T>(eps);
      ParallelFor(0, detail::ToInt(sp.outer, op), 1, [&](int b, int e) {
        std::vector<T> dot(static_cast<size_t>(sp.inner));
        for (int o = b; o < e; ++o) {
          const T* dn = pd + o * sp.inner;
          std::fill(dot.begin(), dot.end(), T(0));
          for (int64_t k = 0; k < sp.size; ++k) {
            const T* r = px + (o * sp.size + k) * sp.inner;
            const T* gr = pg + (o * sp.size + k) * sp.inner;
            for (int64_t i = 0; i < sp.inner; ++i) dot[i] += gr[i] * r[i];
          }
          for (int64_t k = 0; k < sp.size; ++k) {
            const T* r = px + (o * sp.size + k) * sp.inner;
            const T* gr = pg + (o * sp.size + k) * sp.inner;
            T* w = po + (o * sp.size + k) * sp.inner;
            for (int64_t i = 0; i < sp.inner; ++i) {
              // Below eps the denominator is the constant eps; above, d/dx of x / sum|x|.
              const T sign = r[i] > 0 ? T(1) : (r[i] < 0 ? T(-1) : T(0));
              w[i] = dn[i] > teps ? gr[i] / dn[i] - sign * dot[i] / (dn[i] * dn[i]) : gr[i] / dn[i];
            }
          }
        }
      });
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace stereo::nn
