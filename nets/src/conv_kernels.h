// Reference-quality direct convolution kernels on raw buffers, used by ops_conv.cc.
// 2-D convolution is the D = 1 case. Each kernel parallelises over an output-owned dimension with
// a fixed grain and sums in a fixed order, so results are thread-count independent.
#pragma once

#include <cstdint>

namespace stereo::nn::detail {

// Geometry of a grouped 3-D convolution y = conv(x, w).
//   x: n x c_in x id x ih x iw, w: c_out x c_in/groups x kd x kh x kw, y: n x c_out x od x oh x ow
struct ConvGeometry {
  int64_t n = 1, c_in = 1, c_out = 1, groups = 1;
  int64_t in[3] = {1, 1, 1}, kernel[3] = {1, 1, 1}, out[3] = {1, 1, 1};
  int64_t stride[3] = {1, 1, 1}, padding[3] = {0, 0, 0}, dilation[3] = {1, 1, 1};
  bool reference = false;  // ConvKernels::kReference: the direct loops below even when nn_kernels is built
};

// y = conv(x, w) + bias (bias may be null).
template <typename T>
void ConvForward(const ConvGeometry& g, const T* x, const T* w, const T* bias, T* y);
// gx = d<gy, conv(x, w)>/dx (overwrites gx); also the forward pass of a transposed convolution.
template <typename T>
void ConvBackwardData(const ConvGeometry& g, const T* gy, const T* w, T* gx);
// gw = d<gy, conv(x, w)>/dw (overwrites gw).
template <typename T>
void ConvBackwardWeight(const ConvGeometry& g, const T* x, const T* gy, T* gw);

}  // namespace stereo::nn::detail
