// The ConvNet refinement of the LaC ablation (Table 3 row e, StereoDRNet style): warp the right
// image by the disparity, concatenate the photometric error with the left image, encode it and
// the disparity (16 + 16 channels), six dilated residual blocks (dilations 1, 2, 4, 8, 1, 1,
// LeakyReLU 0.2), and a 3x3 conv predicting a residual: out = ReLU(disparity + residual).
// Key names follow the StereoDRNetRefinement class of the official repository (conv1, conv2,
// dilated_blocks.i.{conv1,bn1,conv2,bn2}, final_conv).
#pragma once

#include <memory>
#include <vector>

#include "stereo/nn/blocks.h"

namespace stereo::refine {

// Right image resampled at x - d (the official `reconstruction`: grid x = x / (W - 1) - d / W in
// [0, 1] units, bilinear, zero padding, align_corners = false). right: N x C x H x W,
// disparity: N x 1 x H x W. Differentiable in both.
nn::Tensor WarpRightToLeft(const nn::Tensor& right, const nn::Tensor& disparity);

class ConvNetRefinement : public nn::Module {
 public:
  explicit ConvNetRefinement(nn::Rng* rng);
  // left, right: N x 3 x H x W; disparity: N x 1 x H x W -> N x 1 x H x W.
  nn::Tensor Forward(const nn::Tensor& left, const nn::Tensor& right, const nn::Tensor& disparity);

 private:
  std::shared_ptr<nn::Sequential> conv1_, conv2_, blocks_;
  std::shared_ptr<nn::layers::Conv2d> final_conv_;
};

}  // namespace stereo::refine
