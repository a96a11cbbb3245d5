// Small building blocks shared by the networks (nets/models) and the learned modules
// (modules/lsp, modules/refine/learned), named as the PyTorch idioms they mirror so that
// official state_dict keys map directly:
//   ConvBn2d(...)  == nn.Sequential(nn.Conv2d(..., bias=False), nn.BatchNorm2d)   keys 0.*, 1.*
//   ConvBn3d(...)  == the same with Conv3d / BatchNorm3d
//   Lambda(f)      == a parameter-free step (ReLU, upsampling) that still takes a Sequential slot
#pragma once

#include <functional>
#include <memory>
#include <utility>

#include "stereo/nn/layers.h"
#include "stereo/nn/module.h"

namespace stereo::nn {

class Lambda : public Module {
 public:
  explicit Lambda(std::function<Tensor(const Tensor&)> f) : f_(std::move(f)) {}
  Tensor Forward(const Tensor& x) override { return f_(x); }

 private:
  std::function<Tensor(const Tensor&)> f_;
};

inline std::shared_ptr<Lambda> MakeRelu() { return std::make_shared<Lambda>([](const Tensor& x) { return Relu(x); }); }

// Conv2d without bias (padding = dilation when dilation > 1, else `pad`, as PSMNet's convbn)
// followed by BatchNorm2d.
std::shared_ptr<Sequential> ConvBn2d(int in, int out, int kernel, int stride, int pad, int dilation, Rng* rng);
// Conv3d without bias followed by BatchNorm3d.
std::shared_ptr<Sequential> ConvBn3d(int in, int out, int kernel, int stride, int pad, Rng* rng);
// A plain Conv2d (square kernel).
std::shared_ptr<layers::Conv2d> MakeConv2d(int in, int out, int kernel, int stride, int pad, bool bias, Rng* rng,
                                           int dilation = 1);

// The official initialisation of the LaC / PSMNet code, applied to every layer below `module`:
// conv weights ~ N(0, sqrt(2 / (prod(kernel) * out_channels))) (2-D and 3-D, not transposed),
// batch norm gamma = 1, beta = 0; other tensors (biases, transposed convolutions) keep
// PyTorch's default initialisation from their constructors.
void InitializeLikePsmNet(Module* module, Rng* rng);

}  // namespace stereo::nn
