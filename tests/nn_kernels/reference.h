// Naive direct-loop convolutions in double: the obviously-correct references for the kernels.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels::testing {

inline std::vector<double> RandomVector(size_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<double> v(size);
  for (double& e : v) e = uniform(rng);
  return v;
}

inline std::vector<float> ToFloat(const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); }

// Visits every (n, k, output pixel, c, tap) multiply of a 3-D convolution with the flat indices
// of x, w and y: fn(x_index, w_index, y_index). Out-of-range (padding) taps are skipped.
template <typename Fn>
void ForEachConvTerm(const Conv3dShape& s, Fn&& fn) {
  const int cg = s.c / s.groups, kg = s.k / s.groups;
  const int od = s.out_d(), oh = s.out_h(), ow = s.out_w();
  for (int n = 0; n < s.n; ++n)
    for (int k = 0; k < s.k; ++k) {
      const int g = k / kg;
      for (int z = 0; z < od; ++z)
        for (int y = 0; y < oh; ++y)
          for (int x = 0; x < ow; ++x)
            for (int cc = 0; cc < cg; ++cc) {
              const int c = g * cg + cc;
              for (int kt = 0; kt < s.t; ++kt)
                for (int kr = 0; kr < s.r; ++kr)
                  for (int ks = 0; ks < s.s; ++ks) {
                    const int iz = z * s.stride_d - s.pad_d + kt * s.dilation_d;
                    const int iy = y * s.stride_h - s.pad_h + kr * s.dilation_h;
                    const int ix = x * s.stride_w - s.pad_w + ks * s.dilation_w;
                    if (iz < 0 || iz >= s.d || iy < 0 || iy >= s.h || ix < 0 || ix >= s.w) continue;
                    const size_t xi = (((size_t(n) * s.c + c) * s.d + iz) * s.h + iy) * s.w + ix;
                    const size_t wi = (((size_t(k) * cg + cc) * s.t + kt) * s.r + kr) * s.s + ks;
                    const size_t yi = (((size_t(n) * s.k + k) * od + z) * oh + y) * ow + x;
                    fn(xi, wi, yi);
                  }
            }
    }
}

inline std::vector<double> RefConvForward(const Conv3dShape& s, const std::vector<double>& x,
                                          const std::vector<double>& w, const std::vector<double>* bias) {
  std::vector<double> y(s.OutputSize(), 0.0);
  ForEachConvTerm(s, [&](size_t xi, size_t wi, size_t yi) { y[yi] += w[wi] * x[xi]; });
  if (bias) {
    const size_t pixels = size_t(s.out_d()) * s.out_h() * s.out_w();
    for (size_t i = 0; i < y.size(); ++i) y[i] += (*bias)[(i / pixels) % s.k];
  }
  return y;
}

inline std::vector<double> RefConvBackwardData(const Conv3dShape& s, const std::vector<double>& dy,
                                               const std::vector<double>& w) {
  std::vector<double> dx(s.InputSize(), 0.0);
  ForEachConvTerm(s, [&](size_t xi, size_t wi, size_t yi) { dx[xi] += w[wi] * dy[yi]; });
  return dx;
}

inline std::vector<double> RefConvBackwardWeight(const Conv3dShape& s, const std::vector<double>& dy,
                                                 const std::vector<double>& x) {
  std::vector<double> dw(s.WeightSize(), 0.0);
  ForEachConvTerm(s, [&](size_t xi, size_t wi, size_t yi) { dw[wi] += x[xi] * dy[yi]; });
  return dw;
}

// Transposed convolution written from its own definition (PyTorch's scatter form), not via the
// adjoint: input pixel i with tap t lands on output o = i*stride - pad + t*dilation.
// fn(x_index, w_index, y_index) with w laid out c x k/groups x t x r x s.
template <typename Fn>
void ForEachTransposedTerm(const ConvTranspose3dShape& s, Fn&& fn) {
  const int cg = s.c / s.groups, kg = s.k / s.groups;
  const int od = s.out_d(), oh = s.out_h(), ow = s.out_w();
  for (int n = 0; n < s.n; ++n)
    for (int c = 0; c < s.c; ++c) {
      const int g = c / cg;
      for (int z = 0; z < s.d; ++z)
        for (int y = 0; y < s.h; ++y)
          for (int x = 0; x < s.w; ++x)
            for (int kk = 0; kk < kg; ++kk) {
              const int k = g * kg + kk;
              for (int kt = 0; kt < s.t; ++kt)
                for (int kr = 0; kr < s.r; ++kr)
                  for (int ks = 0; ks < s.s; ++ks) {
                    const int oz = z * s.stride_d - s.pad_d + kt * s.dilation_d;
                    const int oy = y * s.stride_h - s.pad_h + kr * s.dilation_h;
                    const int ox = x * s.stride_w - s.pad_w + ks * s.dilation_w;
                    if (oz < 0 || oz >= od || oy < 0 || oy >= oh || ox < 0 || ox >= ow) continue;
                    const size_t xi = (((size_t(n) * s.c + c) * s.d + z) * s.h + y) * s.w + x;
                    const size_t wi = (((size_t(c) * kg + kk) * s.t + kt) * s.r + kr) * s.s + ks;
                    const size_t yi = (((size_t(n) * s.k + k) * od + oz) * oh + oy) * ow + ox;
                    fn(xi, wi, yi);
                  }
            }
    }
}

}  // namespace stereo::nn::kernels::testing
