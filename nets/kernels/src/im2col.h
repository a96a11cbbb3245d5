// Tiled im2col / col2im for 3-D convolutions (2-D is depth 1).
//
// A column tile holds, for input channels [c_begin, c_end) of one image and output pixels
// [p_begin, p_end) (flattened od*OH*OW + oh*OW + ow), one row per (channel, kt, kr, ks) in the
// weight's order, each row p_end - p_begin long. Out-of-range taps are zeros.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels::internal {

// Geometry of one convolution, precomputed once per call.
struct ConvGeometry {
  explicit ConvGeometry(const Conv3dShape& s)
      : d(s.d), h(s.h), w(s.w), t(s.t), r(s.r), s(s.s),
        od(s.out_d()), oh(s.out_h()), ow(s.out_w()),
        stride_d(s.stride_d), stride_h(s.stride_h), stride_w(s.stride_w),
        pad_d(s.pad_d), pad_h(s.pad_h), pad_w(s.pad_w),
        dil_d(s.dilation_d), dil_h(s.dilation_h), dil_w(s.dilation_w) {}
  int d, h, w, t, r, s, od, oh, ow;
  int stride_d, stride_h, stride_w, pad_d, pad_h, pad_w, dil_d, dil_h, dil_w;
  int64_t InPixels() const { return int64_t(d) * h * w; }
  int64_t OutPixels() const { return int64_t(od) * oh * ow; }
  int Taps() const { return t * r * s; }
};

// Calls fn(row_offset_in_tile, input_row_or_null, iw0, length) for each run of output pixels of the
// tile that share (od, oh): input_row points at x[c][id][ih][0] (null if id/ih is padding), the
// run's j-th pixel reads input column iw0 + j*stride_w.
template <typename Fn>
inline void ForEachRun(const ConvGeometry& g, int64_t p_begin, int64_t p_end, int kt, int kr, int ks,
                       Fn&& fn) {
  const int64_t plane = int64_t(g.oh) * g.ow;
  int od = int(p_begin / plane);
  int oh = int((p_begin % plane) / g.ow);
  int ow = int(p_begin % g.ow);
  int64_t p = p_begin;
  while (p < p_end) {
    const int len = int(std::min<int64_t>(g.ow - ow, p_end - p));
    const int id = od * g.stride_d - g.pad_d + kt * g.dil_d;
    const int ih = oh * g.stride_h - g.pad_h + kr * g.dil_h;
    const bool inside = id >= 0 && id < g.d && ih >= 0 && ih < g.h;
    fn(int(p - p_begin), inside ? int64_t(id) * g.h * g.w + int64_t(ih) * g.w : int64_t(-1),
       ow * g.stride_w - g.pad_w + ks * g.dil_w, len);
    p += len;
    ow = 0;
    if (++oh == g.oh) {
      oh = 0;
      ++od;
    }
  }
}

// Valid j range [lo, hi) of a run: 0 <= iw0 + j*stride < w.
inline void ValidRange(int iw0, int stride, int w, int len, int* lo, int* hi) {
  int a = iw0 >= 0 ? 0 : (-iw0 + stride - 1) / stride;
  int b = iw0 >= w ? 0 : (w - 1 - iw0) / stride + 1;
  *lo = std::min(a, len);
  *hi = std::max(*lo, std::min(b, len));
}

// col (rows = (c_end - c_begin) * taps, row length p_end - p_begin, row stride ld_col) from x of
// one image.
template <typename T>
void Im2ColTile(const ConvGeometry& g, const T* x, int c_begin, int c_end, int64_t p_begin, int64_t p_end,
                T* col, int64_t ld_col) {
  const int64_t in_pixels = g.InPixels();
  T* row = col;
  for (int c = c_begin; c < c_end; ++c) {
    const T* xc = x + c * in_pixels;
    for (int kt = 0; kt < g.t; ++kt) {
      for (int kr = 0; kr < g.r; ++kr) {
        for (int ks = 0; ks < g.s; ++ks, row += ld_col) {
          ForEachRun(g, p_begin, p_end, kt, kr, ks, [&](int off, int64_t in_row, int iw0, int len) {
            T* dst = row + off;
            if (in_row < 0) {
              std::fill(dst, dst + len, T(0));
              return;
            }
            int lo, hi;
            ValidRange(iw0, g.stride_w, g.w, len, &lo, &hi);
            std::fill(dst, dst + lo, T(0));
            const T* src = xc + in_row + iw0;
            if (g.stride_w == 1) {
              std::memcpy(dst + lo, src + lo, sizeof(T) * (hi - lo));
            } else {
              for (int j = lo; j < hi; ++j) dst[j] = src[int64_t(j) * g.stride_w];
            }
            std::fill(dst + hi, dst + len, T(0));
          });
        }
      }
    }
  }
}

// dx[c] += scatter of col rows (the adjoint of Im2ColTile) for channels [c_begin, c_end).
template <typename T>
void Col2ImTileAdd(const ConvGeometry& g, const T* col, int c_begin, int c_end, int64_t p_begin, int64_t p_end,
                   T* dx) {
  const int64_t len_tile = p_end - p_begin;
  const int64_t in_pixels = g.InPixels();
  const T* row = col;
  for (int c = c_begin; c < c_end; ++c) {
    T* xc = dx + c * in_pixels;
    for (int kt = 0; kt < g.t; ++kt) {
      for (int kr = 0; kr < g.r; ++kr) {
        for (int ks = 0; ks < g.s; ++ks, row += len_tile) {
          ForEachRun(g, p_begin, p_end, kt, kr, ks, [&](int off, int64_t in_row, int iw0, int len) {
            if (in_row < 0) return;
            int lo, hi;
            ValidRange(iw0, g.stride_w, g.w, len, &lo, &hi);
            const T* src = row + off;
            T* dst = xc + in_row + iw0;
            if (g.stride_w == 1) {
              for (int j = lo; j < hi; ++j) dst[j] += src[j];
            } else {
              for (int j = lo; j < hi; ++j) dst[int64_t(j) * g.stride_w] += src[j];
            }
          });
        }
      }
    }
  }
}

}  // namespace stereo::nn::kernels::internal
