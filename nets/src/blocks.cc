#include "stereo/nn/blocks.h"

#include <cmath>

namespace stereo::nn {

std::shared_ptr<layers::Conv2d> MakeConv2d(int in, int out, int kernel, int stride, int pad, bool bias, Rng* rng,
                                           int dilation) {
  Conv2dOptions o;
  o.in_channels = in;
  o.out_channels = out;
  o.kernel = {kernel, kernel};
  o.stride = {stride, stride};
  o.padding = {pad, pad};
  o.dilation = {dilation, dilation};
  o.bias = bias;
  return std::make_shared<layers::Conv2d>(o, rng);
}

std::shared_ptr<Sequential> ConvBn2d(int in, int out, int kernel, int stride, int pad, int dilation, Rng* rng) {
  auto seq = std::make_shared<Sequential>();
  seq->Add(MakeConv2d(in, out, kernel, stride, dilation > 1 ? dilation : pad, false, rng, dilation));
  BatchNormOptions bn;
  bn.num_features = out;
  seq->Add(std::make_shared<layers::BatchNorm2d>(bn));
  return seq;
}

std::shared_ptr<Sequential> ConvBn3d(int in, int out, int kernel, int stride, int pad, Rng* rng) {
  auto seq = std::make_shared<Sequential>();
  Conv3dOptions o;
  o.in_channels = in;
  o.out_channels = out;
  o.kernel = {kernel, kernel, kernel};
  o.stride = {stride, stride, stride};
  o.padding = {pad, pad, pad};
  o.bias = false;
  seq->Add(std::make_shared<layers::Conv3d>(o, rng));
  BatchNormOptions bn;
  bn.num_features = out;
  seq->Add(std::make_shared<layers::BatchNorm3d>(bn));
  return seq;
}

void InitializeLikePsmNet(Module* module, Rng* rng) {
  for (const auto& [name, child] : module->children()) {
    Module* m = child.get();
    const bool conv = dynamic_cast<layers::Conv2d*>(m) != nullptr || dynamic_cast<layers::Conv3d*>(m) != nullptr;
    const bool bn = dynamic_cast<layers::BatchNorm*>(m) != nullptr;
    if (conv || bn) {
      for (auto& [key, t] : m->NamedParameters()) {
        if (key != "weight" && key != "bias") continue;
        if (bn) {
          t.Fill(key == "weight" ? 1.0 : 0.0);
        } else if (key == "weight") {
          // fan = prod(kernel) * out_channels, weight shape [out, in / groups, k...].
          int64_t fan = t.shape()[0];
          for (int d = 2; d < t.dim(); ++d) fan *= t.shape()[d];
          const double std_dev = std::sqrt(2.0 / static_cast<double>(fan));
          Tensor init = Tensor::Randn(t.shape(), rng, t.dtype());
          t.CopyFrom(MulScalar(init, std_dev));
        }
      }
    }
    InitializeLikePsmNet(m, rng);
  }
}

}  // namespace stereo::nn
