#include "stereo/nn/layers.h"

#include <cmath>

#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"

namespace stereo::nn {
namespace {

template <size_t N>
bool AllAtLeast(const std::array<int, N>& v, int lo) {
  for (int x : v) if (x < lo) return false;
  return true;
}

bool CheckConv(int in, int out, int groups, bool kernel_ok, bool stride_ok, bool padding_ok, bool dilation_ok,
               std::string* error) {
  std::string e;
  if (in < 1 || out < 1) e = "in_channels and out_channels must be >= 1";
  else if (groups < 1 || in % groups || out % groups) e = "groups must divide in_channels and out_channels";
  else if (!kernel_ok) e = "kernel sizes must be >= 1";
  else if (!stride_ok) e = "strides must be >= 1";
  else if (!padding_ok) e = "paddings must be >= 0";
  else if (!dilation_ok) e = "dilations must be >= 1";
  if (!e.empty() && error) *error = e + " (in " + std::to_string(in) + ", out " + std::to_string(out) + ", groups " +
                                    std::to_string(groups) + ")";
  return e.empty();
}

template <typename Options>
void Validate(const Options& options, const char* what) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(std::string(what) + ": " + error);
}

// PyTorch's default: kaiming_uniform(a = sqrt(5)) for the weight == U(-1/sqrt(fan_in), +).
Tensor UniformInit(const Shape& shape, int64_t fan_in, Rng* rng) {
  const double bound = fan_in > 0 ? 1.0 / std::sqrt(static_cast<double>(fan_in)) : 0.0;
  return Tensor::Rand(shape, -bound, bound, rng);
}

}  // namespace

bool Conv2dOptions::IsValid(std::string* error) const {
  return CheckConv(in_channels, out_channels, groups, AllAtLeast(kernel, 1), AllAtLeast(stride, 1),
                   AllAtLeast(padding, 0), AllAtLeast(dilation, 1), error);
}

bool Conv3dOptions::IsValid(std::string* error) const {
  return CheckConv(in_channels, out_channels, groups, AllAtLeast(kernel, 1), AllAtLeast(stride, 1),
                   AllAtLeast(padding, 0), AllAtLeast(dilation, 1), error);
}

bool ConvTranspose3dOptions::IsValid(std::string* error) const {
  if (!CheckConv(in_channels, out_channels, groups, AllAtLeast(kernel, 1), AllAtLeast(stride, 1),
                 AllAtLeast(padding, 0), AllAtLeast(dilation, 1), error)) {
    return false;
  }
  for (int i = 0; i < 3; ++i) {
    if (output_padding[i] < 0 || (output_padding[i] >= stride[i] && output_padding[i] >= dilation[i])) {
      if (error) *error = "output_padding " + std::to_string(output_padding[i]) + " must be in [0, stride)";
      return false;
    }
  }
  return true;
}

bool BatchNormOptions::IsValid(std::string* error) const {
  if (num_features < 1 || !(eps > 0.0) || !(momentum >= 0.0 && momentum <= 1.0)) {
    if (error) *error = "num_features >= 1, eps > 0, momentum in [0, 1] (got " + std::to_string(num_features) + ", " +
                        std::to_string(eps) + ", " + std::to_string(momentum) + ")";
    return false;
  }
  return true;
}

namespace layers {

Conv2d::Conv2d(const Conv2dOptions& o, Rng* rng) : options_(o) {
  Validate(o, "Conv2d");
  const int64_t fan_in = static_cast<int64_t>(o.in_channels / o.groups) * o.kernel[0] * o.kernel[1];
  weight_ = RegisterParameter("weight", UniformInit({o.out_channels, o.in_channels / o.groups, o.kernel[0], o.kernel[1]}, fan_in, rng));
  if (o.bias) bias_ = RegisterParameter("bias", UniformInit({o.out_channels}, fan_in, rng));
}

Tensor Conv2d::Forward(const Tensor& x) {
  Conv2dParams p;
  p.stride = options_.stride;
  p.padding = options_.padding;
  p.dilation = options_.dilation;
  p.groups = options_.groups;
  return nn::Conv2d(x, weight_, bias_, p);
}

Conv3d::Conv3d(const Conv3dOptions& o, Rng* rng) : options_(o) {
  Validate(o, "Conv3d");
  const int64_t fan_in = static_cast<int64_t>(o.in_channels / o.groups) * o.kernel[0] * o.kernel[1] * o.kernel[2];
  weight_ = RegisterParameter(
      "weight", UniformInit({o.out_channels, o.in_channels / o.groups, o.kernel[0], o.kernel[1], o.kernel[2]}, fan_in, rng));
  if (o.bias) bias_ = RegisterParameter("bias", UniformInit({o.out_channels}, fan_in, rng));
}

Tensor Conv3d::Forward(const Tensor& x) {
  Conv3dParams p;
  p.stride = options_.stride;
  p.padding = options_.padding;
  p.dilation = options_.dilation;
  p.groups = options_.groups;
  return nn::Conv3d(x, weight_, bias_, p);
}

ConvTranspose3d::ConvTranspose3d(const ConvTranspose3dOptions& o, Rng* rng) : options_(o) {
  Validate(o, "ConvTranspose3d");
  // PyTorch computes fan_in from weight.size(1) for transposed convolutions too.
  const int64_t fan_in = static_cast<int64_t>(o.out_channels / o.groups) * o.kernel[0] * o.kernel[1] * o.kernel[2];
  weight_ = RegisterParameter(
      "weight", UniformInit({o.in_channels, o.out_channels / o.groups, o.kernel[0], o.kernel[1], o.kernel[2]}, fan_in, rng));
  if (o.bias) bias_ = RegisterParameter("bias", UniformInit({o.out_channels}, fan_in, rng));
}

Tensor ConvTranspose3d::Forward(const Tensor& x) {
  ConvTranspose3dParams p;
  p.stride = options_.stride;
  p.padding = options_.padding;
  p.output_padding = options_.output_padding;
  p.dilation = options_.dilation;
  p.groups = options_.groups;
  return nn::ConvTranspose3d(x, weight_, bias_, p);
}

BatchNorm::BatchNorm(const BatchNormOptions& o, int input_dims) : options_(o), input_dims_(input_dims) {
  Validate(o, input_dims == 4 ? "BatchNorm2d" : "BatchNorm3d");
  if (o.affine) {
    weight_ = RegisterParameter("weight", Tensor::Ones({o.num_features}));
    bias_ = RegisterParameter("bias", Tensor::Zeros({o.num_features}));
  }
  if (o.track_running_stats) {
    running_mean_ = RegisterBuffer("running_mean", Tensor::Zeros({o.num_features}));
    running_var_ = RegisterBuffer("running_var", Tensor::Ones({o.num_features}));
    num_batches_tracked_ = RegisterBuffer("num_batches_tracked", Tensor::Zeros({}, DType::kI64));
  }
}

Tensor BatchNorm::Forward(const Tensor& x) { return ForwardConsuming(x); }

Tensor BatchNorm::ForwardConsuming(Tensor x) {
  const char* name = input_dims_ == 4 ? "BatchNorm2d" : "BatchNorm3d";
  if (!x.defined() || x.dim() != input_dims_) {
    throw InvalidArgument(std::string(name) + ": expected a " + std::to_string(input_dims_) + "-D input, got " +
                          (x.defined() ? ShapeString(x.shape()) : std::string("undefined")));
  }
  const bool use_batch_stats = training() || !options_.track_running_stats;
  // A Recompute replay runs this forward a second time for the same batch: count it once.
  if (training() && options_.track_running_stats && !InRecompute()) num_batches_tracked_.data<int64_t>()[0] += 1;
  // Eval without tracked statistics normalises with the batch statistics, as PyTorch does.
  return nn::BatchNorm(std::move(x), weight_, bias_, running_mean_, running_var_, use_batch_stats, options_.momentum,
                       options_.eps);
}

}  // namespace layers
}  // namespace stereo::nn
