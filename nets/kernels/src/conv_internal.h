// Generic convolution kernels shared by the conv2d / conv3d / conv_transpose3d entry points.
#pragma once

#include <algorithm>
#include <cstdint>

#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels::internal {

// Per-output-channel post-processing applied to each freshly computed output tile while it is
// still in cache: y = scale*y + (bias or shift), then ReLU if asked. Null pointers mean identity.
template <typename T>
struct Epilogue {
  const T* bias = nullptr;   // added (forward conv bias)
  const T* scale = nullptr;  // folded batch-norm scale
  const T* shift = nullptr;  // folded batch-norm shift
  bool relu = false;

  // Channels [k_begin, k_begin + channels) of a tile `len` pixels wide with row stride ld.
  void Apply(int k_begin, int channels, int len, int64_t ld, T* y) const {
    if (!bias && !scale && !shift && !relu) return;
    for (int kk = 0; kk < channels; ++kk) {
      T* row = y + kk * ld;
      const T a = scale ? scale[k_begin + kk] : T(1);
      const T b = (bias ? bias[k_begin + kk] : T(0)) + (shift ? shift[k_begin + kk] : T(0));
      if (relu) {
        for (int j = 0; j < len; ++j) row[j] = std::max(T(0), a * row[j] + b);
      } else {
        for (int j = 0; j < len; ++j) row[j] = a * row[j] + b;
      }
    }
  }
};

// Throws InvalidArgument "<function>: invalid shape: <why>" if the shape is invalid.
void CheckShape(const Conv3dShape& shape, const char* function);

template <typename T>
void ConvForward(const Conv3dShape& shape, const T* x, const T* w, const Epilogue<T>& epilogue, T* y);
template <typename T>
void ConvBackwardData(const Conv3dShape& shape, const T* dy, const T* w, T* dx);
// dbias may be null.
template <typename T>
void ConvBackwardWeight(const Conv3dShape& shape, const T* dy, const T* x, T* dw, T* dbias);
// Float im2col tiles (CPUs without AVX2) of one call of the pass with `threads` workers; Eigen's
// own GEMM packing buffers are not counted.
int64_t Im2ColWorkspaceBytes(const Conv3dShape& shape, ConvPass pass, int threads);
// dbias[k] = sum over images and pixels of dy (n x k x pixels), accumulated in double.
template <typename T>
void BiasGradient(int n, int k, int64_t pixels, const T* dy, T* dbias);
// The same sums (same bits) for float with AVX-512 (bias_gradient.cc); BiasGradient calls it where
// UseAvx512Sgemm().
void BiasGradientAvx512(int n, int k, int64_t pixels, const float* dy, float* dbias);

}  // namespace stereo::nn::kernels::internal
