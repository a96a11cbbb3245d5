// GA-Net's input preparation (ganet_deep.h): per-image, per-channel normalisation and the
// bottom-right zero padding to a multiple of the network's stride.
#include <cmath>
#include <string>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/nn/models/ganet_deep.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {

Tensor GanetNormalize(const Tensor& image) {
  if (!image.defined() || image.dim() != 4 || image.dtype() == DType::kI64) {
    throw InvalidArgument("GanetNormalize: expected an N x C x H x W float image, got " +
                          (image.defined() ? ShapeString(image.shape()) : std::string("undefined")));
  }
  const int64_t planes = image.size(0) * image.size(1), hw = image.size(2) * image.size(3);
  const std::vector<double> v = image.ToDoubleVector();
  std::vector<double> out(v.size());
  for (int64_t p = 0; p < planes; ++p) {
    double mean = 0.0, var = 0.0;
    for (int64_t i = 0; i < hw; ++i) mean += v[p * hw + i];
    mean /= static_cast<double>(hw);
    for (int64_t i = 0; i < hw; ++i) var += (v[p * hw + i] - mean) * (v[p * hw + i] - mean);
    const double sd = std::sqrt(var / static_cast<double>(hw));
    for (int64_t i = 0; i < hw; ++i) out[p * hw + i] = sd > 0.0 ? (v[p * hw + i] - mean) / sd : 0.0;
  }
  Tensor t = Tensor::FromVector(out, image.shape());
  return t.To(image.dtype()).Detach();
}

Tensor GanetPadToMultiple(const Tensor& image, int multiple, int64_t* pad_top, int64_t* pad_left) {
  if (!image.defined() || image.dim() != 4 || multiple < 1) {
    throw InvalidArgument("GanetPadToMultiple: expected an N x C x H x W image and multiple >= 1");
  }
  const int64_t h = image.size(2), w = image.size(3);
  const int64_t top = (h + multiple - 1) / multiple * multiple - h, left = (w + multiple - 1) / multiple * multiple - w;
  if (pad_top) *pad_top = top;
  if (pad_left) *pad_left = left;
  return (top == 0 && left == 0) ? image : Pad(image, {left, 0, top, 0});
}

}  // namespace stereo::nn::models
