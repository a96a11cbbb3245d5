// Public conv2d / conv3d / conv_transpose3d entry points: validate, then map onto the generic
// 3-D kernels (conv2d = depth 1; a transposed conv is the backward-data pass of its adjoint conv).
#include <string>
#include <type_traits>

#include "conv_internal.h"
#include "conv_slab.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

void CheckTransposed(const ConvTranspose3dShape& shape, const char* function) {
  std::string error;
  if (!shape.IsValid(&error)) throw InvalidArgument(std::string(function) + ": invalid shape: " + error);
}

void Check2d(const Conv2dShape& shape, const char* function) {
  std::string error;
  if (!shape.IsValid(&error)) throw InvalidArgument(std::string(function) + ": invalid shape: " + error);
}

}  // namespace

template <typename T>
void Conv3dForward(const Conv3dShape& shape, const T* x, const T* w, const T* bias, T* y) {
  internal::CheckShape(shape, "Conv3dForward");
  internal::Epilogue<T> epilogue;
  epilogue.bias = bias;
  internal::ConvForward(shape, x, w, epilogue, y);
}

template <typename T>
void Conv3dBackwardData(const Conv3dShape& shape, const T* dy, const T* w, T* dx) {
  internal::CheckShape(shape, "Conv3dBackwardData");
  internal::ConvBackwardData(shape, dy, w, dx);
}

template <typename T>
void Conv3dBackwardWeight(const Conv3dShape& shape, const T* dy, const T* x, T* dw, T* dbias) {
  internal::CheckShape(shape, "Conv3dBackwardWeight");
  internal::ConvBackwardWeight(shape, dy, x, dw, dbias);
}

template <typename T>
void Conv2dForward(const Conv2dShape& shape, const T* x, const T* w, const T* bias, T* y) {
  Check2d(shape, "Conv2dForward");
  internal::Epilogue<T> epilogue;
  epilogue.bias = bias;
  internal::ConvForward(Conv3dShape::From2d(shape), x, w, epilogue, y);
}

template <typename T>
void Conv2dBackwardData(const Conv2dShape& shape, const T* dy, const T* w, T* dx) {
  Check2d(shape, "Conv2dBackwardData");
  internal::ConvBackwardData(Conv3dShape::From2d(shape), dy, w, dx);
}

template <typename T>
void Conv2dBackwardWeight(const Conv2dShape& shape, const T* dy, const T* x, T* dw, T* dbias) {
  Check2d(shape, "Conv2dBackwardWeight");
  internal::ConvBackwardWeight(Conv3dShape::From2d(shape), dy, x, dw, dbias);
}

template <typename T>
void ConvTranspose3dForward(const ConvTranspose3dShape& shape, const T* x, const T* w, const T* bias, T* y) {
  CheckTransposed(shape, "ConvTranspose3dForward");
  const Conv3dShape adjoint = shape.AdjointConv();
  if constexpr (std::is_same_v<T, float>) {
    if (internal::SlabAvailable()) {
      // Stride-phase decomposition with the bias added while each output tile is in cache.
      internal::Epilogue<float> epilogue;
      epilogue.bias = bias;
      internal::SlabConvBackwardData(adjoint, x, w, epilogue, y);
      return;
    }
  }
  internal::ConvBackwardData(adjoint, x, w, y);
  if (bias) {
    internal::Epilogue<T> epilogue;
    epilogue.bias = bias;
    const int64_t pixels = int64_t(adjoint.d) * adjoint.h * adjoint.w;
    // One chunk per (image, channel) plane; each element is touched once, so any split is exact.
    ParallelFor(0, shape.n * shape.k, 1, [&](int begin, int end) {
      for (int plane = begin; plane < end; ++plane) {
        epilogue.Apply(plane % shape.k, 1, int(pixels), pixels, y + int64_t(plane) * pixels);
      }
    });
  }
}

template <typename T>
void ConvTranspose3dBackwardData(const ConvTranspose3dShape& shape, const T* dy, const T* w, T* dx) {
  CheckTransposed(shape, "ConvTranspose3dBackwardData");
  internal::ConvForward(shape.AdjointConv(), dy, w, internal::Epilogue<T>(), dx);
}

template <typename T>
void ConvTranspose3dBackwardWeight(const ConvTranspose3dShape& shape, const T* dy, const T* x, T* dw, T* dbias) {
  CheckTransposed(shape, "ConvTranspose3dBackwardWeight");
  // The adjoint conv maps our output (its input) to our input (its output): its weight gradient
  // pairs its "input" dy with its "output gradient" x.
  const Conv3dShape adjoint = shape.AdjointConv();
  internal::ConvBackwardWeight(adjoint, x, dy, dw, static_cast<T*>(nullptr));
  if (dbias) {
    internal::BiasGradient(shape.n, shape.k, int64_t(adjoint.d) * adjoint.h * adjoint.w, dy, dbias);
  }
}

void Conv2dForwardFused(const Conv2dShape& shape, const float* x, const float* w, const float* scale,
                        const float* shift, bool relu, float* y) {
  Check2d(shape, "Conv2dForwardFused");
  internal::Epilogue<float> epilogue;
  epilogue.scale = scale;
  epilogue.shift = shift;
  epilogue.relu = relu;
  internal::ConvForward(Conv3dShape::From2d(shape), x, w, epilogue, y);
}

void Conv3dForwardFused(const Conv3dShape& shape, const float* x, const float* w, const float* scale,
                        const float* shift, bool relu, float* y) {
  internal::CheckShape(shape, "Conv3dForwardFused");
  internal::Epilogue<float> epilogue;
  epilogue.scale = scale;
  epilogue.shift = shift;
  epilogue.relu = relu;
  internal::ConvForward(shape, x, w, epilogue, y);
}

namespace {
size_t WorkspaceBytes(const Conv3dShape& shape, ConvPass pass, int threads) {
  if (threads <= 0) threads = NumThreads();
  return size_t(internal::SlabAvailable() ? internal::SlabWorkspaceBytes(shape, pass, threads)
                                          : internal::Im2ColWorkspaceBytes(shape, pass, threads));
}
}  // namespace

size_t Conv3dWorkspaceBytes(const Conv3dShape& shape, int threads, ConvPass pass) {
  internal::CheckShape(shape, "Conv3dWorkspaceBytes");
  return WorkspaceBytes(shape, pass, threads);
}

size_t Conv2dWorkspaceBytes(const Conv2dShape& shape, int threads, ConvPass pass) {
  Check2d(shape, "Conv2dWorkspaceBytes");
  return WorkspaceBytes(Conv3dShape::From2d(shape), pass, threads);
}

size_t ConvTranspose3dWorkspaceBytes(const ConvTranspose3dShape& shape, int threads, ConvPass pass) {
  CheckTransposed(shape, "ConvTranspose3dWorkspaceBytes");
  // Forward runs the adjoint's backward-data pass and backward-data its forward pass.
  const ConvPass adjoint_pass = pass == ConvPass::kForward        ? ConvPass::kBackwardData
                                : pass == ConvPass::kBackwardData ? ConvPass::kForward
                                                                  : ConvPass::kBackwardWeight;
  return WorkspaceBytes(shape.AdjointConv(), adjoint_pass, threads);
}

#define STEREO_NN_INSTANTIATE(T)                                                                           \
  template void Conv2dForward<T>(const Conv2dShape&, const T*, const T*, const T*, T*);                   \
  template void Conv2dBackwardData<T>(const Conv2dShape&, const T*, const T*, T*);                        \
  template void Conv2dBackwardWeight<T>(const Conv2dShape&, const T*, const T*, T*, T*);                  \
  template void Conv3dForward<T>(const Conv3dShape&, const T*, const T*, const T*, T*);                   \
  template void Conv3dBackwardData<T>(const Conv3dShape&, const T*, const T*, T*);                        \
  template void Conv3dBackwardWeight<T>(const Conv3dShape&, const T*, const T*, T*, T*);                  \
  template void ConvTranspose3dForward<T>(const ConvTranspose3dShape&, const T*, const T*, const T*, T*); \
  template void ConvTranspose3dBackwardData<T>(const ConvTranspose3dShape&, const T*, const T*, T*);      \
  template void ConvTranspose3dBackwardWeight<T>(const ConvTranspose3dShape&, const T*, const T*, T*, T*);
STEREO_NN_INSTANTIATE(float)
STEREO_NN_INSTANTIATE(double)
#undef STEREO_NN_INSTANTIATE

}  // namespace stereo::nn::kernels
