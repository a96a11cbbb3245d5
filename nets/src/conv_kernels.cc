#include "conv_kernels.h"

#include <algorithm>
#include <cstring>

#include "stereo/base/parallel.h"

namespace stereo::nn::detail {
namespace {

// Output positions o in [0, out) whose input position o * s - p + k * d lies in [0, in).
void ValidRange(int64_t in, int64_t out, int64_t s, int64_t p, int64_t offset, int64_t* lo, int64_t* hi) {
  // o * s + (offset - p) >= 0  and  < in
  const int64_t shift = offset - p;
  int64_t a = shift >= 0 ? 0 : (-shift + s - 1) / s;
  int64_t b = in - shift <= 0 ? 0 : (in - shift + s - 1) / s;
  *lo = std::min(a, out);
  *hi = std::max(*lo, std::min(b, out));
}

// Calls f(ix_base_d, ix_base_h, od, oh, ow_lo, ow_hi, iw0) for every output row that a kernel
// tap (kd, kh, kw) reads from inside the input; input x index = iw0 + ow * stride_w.
template <typename F>
void ForTap(const ConvGeometry& g, int64_t kd, int64_t kh, int64_t kw, F f) {
  int64_t d_lo, d_hi, h_lo, h_hi, w_lo, w_hi;
  ValidRange(g.in[0], g.out[0], g.stride[0], g.padding[0], kd * g.dilation[0], &d_lo, &d_hi);
  ValidRange(g.in[1], g.out[1], g.stride[1], g.padding[1], kh * g.dilation[1], &h_lo, &h_hi);
  ValidRange(g.in[2], g.out[2], g.stride[2], g.padding[2], kw * g.dilation[2], &w_lo, &w_hi);
  if (w_lo >= w_hi) return;
  const int64_t iw0 = kw * g.dilation[2] - g.padding[2];
  for (int64_t od = d_lo; od < d_hi; ++od) {
    const int64_t id = od * g.stride[0] - g.padding[0] + kd * g.dilation[0];
    for (int64_t oh = h_lo; oh < h_hi; ++oh) {
      const int64_t ih = oh * g.stride[1] - g.padding[1] + kh * g.dilation[1];
      f((id * g.in[1] + ih) * g.in[2], (od * g.out[1] + oh) * g.out[2], w_lo, w_hi, iw0);
    }
  }
}

}  // namespace

template <typename T>
void ConvForward(const ConvGeometry& g, const T* x, const T* w, const T* bias, T* y) {
  const int64_t in_plane = g.in[0] * g.in[1] * g.in[2];
  const int64_t out_plane = g.out[0] * g.out[1] * g.out[2];
  const int64_t ksize = g.kernel[0] * g.kernel[1] * g.kernel[2];
  const int64_t cin_g = g.c_in / g.groups, cout_g = g.c_out / g.groups;
  const int64_t sw = g.stride[2];
  ParallelFor(0, static_cast<int>(g.n * g.c_out), 1, [&](int b, int e) {
    for (int job = b; job < e; ++job) {
      const int64_t n = job / g.c_out, co = job % g.c_out, grp = co / cout_g;
      T* yp = y + job * out_plane;
      const T init = bias ? bias[co] : T(0);
      for (int64_t i = 0; i < out_plane; ++i) yp[i] = init;
      for (int64_t cig = 0; cig < cin_g; ++cig) {
        const T* xp = x + (n * g.c_in + grp * cin_g + cig) * in_plane;
        const T* wp = w + (co * cin_g + cig) * ksize;
        for (int64_t kd = 0; kd < g.kernel[0]; ++kd)
          for (int64_t kh = 0; kh < g.kernel[1]; ++kh)
            for (int64_t kw = 0; kw < g.kernel[2]; ++kw) {
              const T wv = wp[(kd * g.kernel[1] + kh) * g.kernel[2] + kw];
              ForTap(g, kd, kh, kw, [&](int64_t xrow, int64_t yrow, int64_t lo, int64_t hi, int64_t iw0) {
                const T* xr = xp + xrow + iw0;
                T* yr = yp + yrow;
                for (int64_t ow = lo; ow < hi; ++ow) yr[ow] += wv * xr[ow * sw];
              });
            }
      }
    }
  });
}

template <typename T>
void ConvBackwardData(const ConvGeometry& g, const T* gy, const T* w, T* gx) {
  const int64_t in_plane = g.in[0] * g.in[1] * g.in[2];
  const int64_t out_plane = g.out[0] * g.out[1] * g.out[2];
  const int64_t ksize = g.kernel[0] * g.kernel[1] * g.kernel[2];
  const int64_t cin_g = g.c_in / g.groups, cout_g = g.c_out / g.groups;
  const int64_t sw = g.stride[2];
  ParallelFor(0, static_cast<int>(g.n * g.c_in), 1, [&](int b, int e) {
    for (int job = b; job < e; ++job) {
      const int64_t n = job / g.c_in, ci = job % g.c_in, grp = ci / cin_g, cig = ci % cin_g;
      T* xp = gx + job * in_plane;
      std::memset(xp, 0, sizeof(T) * in_plane);
      for (int64_t cog = 0; cog < cout_g; ++cog) {
        const int64_t co = grp * cout_g + cog;
        const T* yp = gy + (n * g.c_out + co) * out_plane;
        const T* wp = w + (co * cin_g + cig) * ksize;
        for (int64_t kd = 0; kd < g.kernel[0]; ++kd)
          for (int64_t kh = 0; kh < g.kernel[1]; ++kh)
            for (int64_t kw = 0; kw < g.kernel[2]; ++kw) {
              const T wv = wp[(kd * g.kernel[1] + kh) * g.kernel[2] + kw];
              ForTap(g, kd, kh, kw, [&](int64_t xrow, int64_t yrow, int64_t lo, int64_t hi, int64_t iw0) {
                T* xr = xp + xrow + iw0;
                const T* yr = yp + yrow;
                for (int64_t ow = lo; ow < hi; ++ow) xr[ow * sw] += wv * yr[ow];
              });
            }
      }
    }
  });
}

template <typename T>
void ConvBackwardWeight(const ConvGeometry& g, const T* x, const T* gy, T* gw) {
  const int64_t in_plane = g.in[0] * g.in[1] * g.in[2];
  const int64_t out_plane = g.out[0] * g.out[1] * g.out[2];
  const int64_t ksize = g.kernel[0] * g.kernel[1] * g.kernel[2];
  const int64_t cin_g = g.c_in / g.groups, cout_g = g.c_out / g.groups;
  const int64_t sw = g.stride[2];
  ParallelFor(0, static_cast<int>(g.c_out * cin_g), 1, [&](int b, int e) {
    for (int job = b; job < e; ++job) {
      const int64_t co = job / cin_g, cig = job % cin_g, grp = co / cout_g;
      T* wp = gw + job * ksize;
      for (int64_t kd = 0; kd < g.kernel[0]; ++kd)
        for (int64_t kh = 0; kh < g.kernel[1]; ++kh)
          for (int64_t kw = 0; kw < g.kernel[2]; ++kw) {
            double acc = 0.0;
            for (int64_t n = 0; n < g.n; ++n) {
              const T* xp = x + (n * g.c_in + grp * cin_g + cig) * in_plane;
              const T* yp = gy + (n * g.c_out + co) * out_plane;
              ForTap(g, kd, kh, kw, [&](int64_t xrow, int64_t yrow, int64_t lo, int64_t hi, int64_t iw0) {
                const T* xr = xp + xrow + iw0;
                const T* yr = yp + yrow;
                T row = 0;
                for (int64_t ow = lo; ow < hi; ++ow) row += xr[ow * sw] * yr[ow];
                acc += row;
              });
            }
            wp[(kd * g.kernel[1] + kh) * g.kernel[2] + kw] = static_cast<T>(acc);
          }
    }
  });
}

template void ConvForward<float>(const ConvGeometry&, const float*, const float*, const float*, float*);
template void ConvForward<double>(const ConvGeometry&, const double*, const double*, const double*, double*);
template void ConvBackwardData<float>(const ConvGeometry&, const float*, const float*, float*);
template void ConvBackwardData<double>(const ConvGeometry&, const double*, const double*, double*);
template void ConvBackwardWeight<float>(const ConvGeometry&, const float*, const float*, float*);
template void ConvBackwardWeight<double>(const ConvGeometry&, const double*, const double*, double*);

}  // namespace stereo::nn::detail
