// Conv2d / Conv3d / ConvTranspose3d as autograd ops over the direct kernels in conv_kernels.cc.
// One geometry covers all three: Conv2d is the depth-1 case, and a transposed convolution is the
// data-gradient of the convolution that maps its output back to its input.
#include "conv_kernels.h"
#include "op_util.h"
#include "stereo/nn/kernels.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {
using detail::ConvGeometry;

kernels::Conv3dShape ToShape(const ConvGeometry& g) {
  kernels::Conv3dShape s;
  s.n = static_cast<int>(g.n);
  s.c = static_cast<int>(g.c_in);
  s.d = static_cast<int>(g.in[0]);
  s.h = static_cast<int>(g.in[1]);
  s.w = static_cast<int>(g.in[2]);
  s.k = static_cast<int>(g.c_out);
  s.t = static_cast<int>(g.kernel[0]);
  s.r = static_cast<int>(g.kernel[1]);
  s.s = static_cast<int>(g.kernel[2]);
  s.stride_d = static_cast<int>(g.stride[0]);
  s.stride_h = static_cast<int>(g.stride[1]);
  s.stride_w = static_cast<int>(g.stride[2]);
  s.pad_d = static_cast<int>(g.padding[0]);
  s.pad_h = static_cast<int>(g.padding[1]);
  s.pad_w = static_cast<int>(g.padding[2]);
  s.dilation_d = static_cast<int>(g.dilation[0]);
  s.dilation_h = static_cast<int>(g.dilation[1]);
  s.dilation_w = static_cast<int>(g.dilation[2]);
  s.groups = static_cast<int>(g.groups);
  return s;
}

// The three passes of one convolution geometry: stereo::nn_kernels (im2col + GEMM), or the direct
// loops of conv_kernels.cc when g.reference selects them (ConvKernels::kReference).
template <typename T>
void Forward(const ConvGeometry& g, const T* x, const T* w, const T* bias, T* y) {
  if (!g.reference) return kernels::Conv3dForward<T>(ToShape(g), x, w, bias, y);
  detail::ConvForward<T>(g, x, w, bias, y);
}
template <typename T>
void BackwardData(const ConvGeometry& g, const T* gy, const T* w, T* gx) {
  if (!g.reference) return kernels::Conv3dBackwardData<T>(ToShape(g), gy, w, gx);
  detail::ConvBackwardData<T>(g, gy, w, gx);
}
template <typename T>
void BackwardWeight(const ConvGeometry& g, const T* x, const T* gy, T* gw) {
  if (!g.reference) return kernels::Conv3dBackwardWeight<T>(ToShape(g), gy, x, gw, nullptr);
  detail::ConvBackwardWeight<T>(g, x, gy, gw);
}

using detail::DispatchFloat;

std::string Triple(const int64_t* v) {
  return "(" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " + std::to_string(v[2]) + ")";
}

void CheckParams(const char* op, const ConvGeometry& g) {
  for (int i = 0; i < 3; ++i) {
    if (g.stride[i] < 1 || g.dilation[i] < 1 || g.padding[i] < 0) {
      throw InvalidArgument(std::string(op) + ": stride " + Triple(g.stride) + " and dilation " +
                            Triple(g.dilation) + " must be >= 1, padding " + Triple(g.padding) + " >= 0");
    }
  }
  if (g.groups < 1 || g.c_in % g.groups != 0 || g.c_out % g.groups != 0) {
    throw InvalidArgument(std::string(op) + ": groups = " + std::to_string(g.groups) +
                          " must divide in channels " + std::to_string(g.c_in) + " and out channels " +
                          std::to_string(g.c_out));
  }
}

void CheckBias(const char* op, const Tensor& x, const Tensor& bias, int64_t channels) {
  if (!bias.defined()) return;
  detail::CheckSameDType(x, bias, op);
  if (bias.dim() != 1 || bias.shape()[0] != channels) {
    throw InvalidArgument(std::string(op) + ": bias shape " + ShapeString(bias.shape()) + ", expected [" +
                          std::to_string(channels) + "]");
  }
}

Tensor BiasGrad(const Tensor& g) {  // sum over all dims but 1
  const detail::DimSplit s = detail::SplitAt(g.shape(), 1);
  Tensor gb = Tensor::Zeros({s.size}, g.dtype());
  DispatchFloat(g.dtype(), "conv bias", [&](auto zero) {
    using T = decltype(zero);
    const T* pg = g.data<T>();
    T* o = gb.data<T>();
    for (int64_t c = 0; c < s.size; ++c) {
      double acc = 0.0;
      for (int64_t n = 0; n < s.outer; ++n) {
        const T* p = pg + (n * s.size + c) * s.inner;
        for (int64_t i = 0; i < s.inner; ++i) acc += p[i];
      }
      o[c] = static_cast<T>(acc);
    }
  });
  return gb;
}

// The live MacCounters of this thread, innermost last.
thread_local std::vector<MacCounter*> mac_counters;

void CountMacs(const ConvGeometry& g) {
  if (mac_counters.empty()) return;
  const int64_t macs = g.n * g.c_out * g.out[0] * g.out[1] * g.out[2] * (g.c_in / g.groups) * g.kernel[0] *
                       g.kernel[1] * g.kernel[2];
  for (MacCounter* c : mac_counters) c->Add(macs);
}

// x: n x c_in x (in), weight: c_out x c_in/groups x (kernel). Shapes already in 5-D form.
Tensor ConvImpl(const char* op, const Tensor& x, const Tensor& w, const Tensor& bias, ConvGeometry g,
                const Shape& out_shape_user) {
  Tensor y = Tensor::Empty({g.n, g.c_out, g.out[0], g.out[1], g.out[2]}, x.dtype());
  CountMacs(g);
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    Forward<T>(g, x.data<T>(), w.data<T>(), bias.defined() ? bias.data<T>() : nullptr, y.data<T>());
  });
  y = y.Reshape(out_shape_user);
  const Tensor xs = x.Detach(), ws = w.Detach();
  const bool need_x = x.requires_grad(), need_w = w.requires_grad();
  const bool need_b = bias.defined() && bias.requires_grad();
  const Shape x_shape = x.shape(), w_shape = w.shape();
  RecordOp(op, {x, w, bias}, &y, [=](const Tensor& gy) {
    Tensor gx, gw, gb;
    DispatchFloat(gy.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      if (need_x) {
        gx = Tensor::Empty(x_shape, gy.dtype());
        BackwardData<T>(g, gy.data<T>(), ws.data<T>(), gx.data<T>());
      }
      if (need_w) {
        gw = Tensor::Empty(w_shape, gy.dtype());
        BackwardWeight<T>(g, xs.data<T>(), gy.data<T>(), gw.data<T>());
      }
    });
    if (need_b) gb = BiasGrad(gy);
    return std::vector<Tensor>{gx, gw, gb};
  });
  return y;
}

int64_t ConvOut(int64_t in, int64_t k, int64_t s, int64_t p, int64_t d) {
  return (in + 2 * p - d * (k - 1) - 1) / s + 1;
}

Tensor ConvNd(const char* op, const Tensor& x, const Tensor& w, const Tensor& bias, int spatial,
              const int* stride, const int* padding, const int* dilation, int groups, ConvKernels kernels) {
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckFloatTensor(w, op, "weight");
  detail::CheckSameDType(x, w, op);
  detail::CheckDim(x, 2 + spatial, op, "input");
  detail::CheckDim(w, 2 + spatial, op, "weight");
  ConvGeometry g;
  g.n = x.shape()[0];
  g.c_in = x.shape()[1];
  g.c_out = w.shape()[0];
  g.groups = groups;
  g.reference = kernels == ConvKernels::kReference;
  const int first = 3 - spatial;  // 2-D convs use depth 1
  for (int i = 0; i < spatial; ++i) {
    g.in[first + i] = x.shape()[2 + i];
    g.kernel[first + i] = w.shape()[2 + i];
    g.stride[first + i] = stride[i];
    g.padding[first + i] = padding[i];
    g.dilation[first + i] = dilation[i];
  }
  CheckParams(op, g);
  if (w.shape()[1] * groups != g.c_in) {
    throw InvalidArgument(std::string(op) + ": weight " + ShapeString(w.shape()) + " expects " +
                          std::to_string(w.shape()[1] * groups) + " input channels, input " +
                          ShapeString(x.shape()) + " has " + std::to_string(g.c_in));
  }
  CheckBias(op, x, bias, g.c_out);
  Shape out_shape{g.n, g.c_out};
  for (int i = 0; i < 3; ++i) {
    g.out[i] = ConvOut(g.in[i], g.kernel[i], g.stride[i], g.padding[i], g.dilation[i]);
    if (g.out[i] < 1) {
      throw InvalidArgument(std::string(op) + ": input " + ShapeString(x.shape()) + " is smaller than the dilated kernel " +
                            ShapeString(w.shape()) + " with padding " + Triple(g.padding));
    }
    if (i >= first) out_shape.push_back(g.out[i]);
  }
  return ConvImpl(op, x, w, bias, g, out_shape);
}

}  // namespace

MacCounter::MacCounter() { mac_counters.push_back(this); }
MacCounter::~MacCounter() {
  for (size_t i = mac_counters.size(); i-- > 0;) {
    if (mac_counters[i] == this) {
      mac_counters.erase(mac_counters.begin() + static_cast<std::ptrdiff_t>(i));
      break;
    }
  }
}

Tensor Conv2d(const Tensor& x, const Tensor& weight, const Tensor& bias, const Conv2dParams& p) {
  return ConvNd("Conv2d", x, weight, bias, 2, p.stride.data(), p.padding.data(), p.dilation.data(), p.groups,
                p.kernels);
}

Tensor Conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, const Conv3dParams& p) {
  return ConvNd("Conv3d", x, weight, bias, 3, p.stride.data(), p.padding.data(), p.dilation.data(), p.groups,
                p.kernels);
}

Tensor ConvTranspose3d(const Tensor& x, const Tensor& w, const Tensor& bias, const ConvTranspose3dParams& p) {
  const char* op = "ConvTranspose3d";
  detail::CheckFloatTensor(x, op, "input");
  detail::CheckFloatTensor(w, op, "weight");
  detail::CheckSameDType(x, w, op);
  detail::CheckDim(x, 5, op, "input");
  detail::CheckDim(w, 5, op, "weight");
  if (w.shape()[0] != x.shape()[1]) {
    throw InvalidArgument(std::string(op) + ": weight " + ShapeString(w.shape()) + " expects " +
                          std::to_string(w.shape()[0]) + " input channels, input " + ShapeString(x.shape()) +
                          " has " + std::to_string(x.shape()[1]));
  }
  // The equivalent forward convolution maps our output (its input) to our input (its output).
  ConvGeometry g;
  g.n = x.shape()[0];
  g.c_out = x.shape()[1];
  g.c_in = w.shape()[1] * p.groups;
  g.groups = p.groups;
  g.reference = p.kernels == ConvKernels::kReference;
  for (int i = 0; i < 3; ++i) {
    g.out[i] = x.shape()[2 + i];
    g.kernel[i] = w.shape()[2 + i];
    g.stride[i] = p.stride[i];
    g.padding[i] = p.padding[i];
    g.dilation[i] = p.dilation[i];
  }
  CheckParams(op, g);
  CheckBias(op, x, bias, g.c_in);
  for (int i = 0; i < 3; ++i) {
    if (p.output_padding[i] < 0 || (p.output_padding[i] >= p.stride[i] && p.output_padding[i] >= p.dilation[i])) {
      throw InvalidArgument(std::string(op) + ": output_padding " + std::to_string(p.output_padding[i]) +
                            " must be >= 0 and smaller than stride or dilation");
    }
    g.in[i] = (g.out[i] - 1) * g.stride[i] - 2 * g.padding[i] + g.dilation[i] * (g.kernel[i] - 1) +
              p.output_padding[i] + 1;
    if (g.in[i] < 1) throw InvalidArgument(std::string(op) + ": empty output for input " + ShapeString(x.shape()));
  }
  Tensor y = Tensor::Empty({g.n, g.c_in, g.in[0], g.in[1], g.in[2]}, x.dtype());
  CountMacs(g);
  DispatchFloat(x.dtype(), op, [&](auto zero) {
    using T = decltype(zero);
    BackwardData<T>(g, x.data<T>(), w.data<T>(), y.data<T>());
    if (bias.defined()) {
      const T* b = bias.data<T>();
      T* py = y.data<T>();
      const int64_t plane = g.in[0] * g.in[1] * g.in[2];
      for (int64_t n = 0; n < g.n; ++n)
        for (int64_t c = 0; c < g.c_in; ++c)
          for (int64_t i = 0; i < plane; ++i) py[(n * g.c_in + c) * plane + i] += b[c];
    }
  });
  const Tensor xs = x.Detach(), ws = w.Detach();
  const bool need_x = x.requires_grad(), need_w = w.requires_grad();
  const bool need_b = bias.defined() && bias.requires_grad();
  const Shape x_shape = x.shape(), w_shape = w.shape();
  RecordOp(op, {x, w, bias}, &y, [=](const Tensor& gy) {
    Tensor gx, gw, gb;
    DispatchFloat(gy.dtype(), op, [&](auto zero) {
      using T = decltype(zero);
      if (need_x) {  // adjoint of the adjoint: the forward convolution
        gx = Tensor::Empty(x_shape, gy.dtype());
        Forward<T>(g, gy.data<T>(), ws.data<T>(), nullptr, gx.data<T>());
      }
      if (need_w) {  // the conv's weight gradient with its "input" = gy and "output grad" = x
        gw = Tensor::Empty(w_shape, gy.dtype());
        BackwardWeight<T>(g, gy.data<T>(), xs.data<T>(), gw.data<T>());
      }
    });
    if (need_b) gb = BiasGrad(gy);
    return std::vector<Tensor>{gx, gw, gb};
  });
  return y;
}

}  // namespace stereo::nn
