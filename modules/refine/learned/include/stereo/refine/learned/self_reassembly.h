// Cost / disparity self-reassembling (LaC Eqs. 2-4): CSR re-assembles each pixel's cost
// distribution, DSR its disparity, from K neighbours whose positions (offsets) and weights
// (sigmoid modulation) a U-Net predicts from the left image.
//
//   feature    = UNet(left)                                   (64 channels, full resolution)
//   offset     = p_conv(feature)          N x 2K x H x W      (rows dy_0..dy_{K-1}, then dx_*)
//   modulation = sigmoid(m_conv(feature)) N x K x H x W
//   out        = nn::CostReassemble(value, offset, modulation)  (one fused op, memory flat in K)
//
// As in the official code, backward hooks scale the gradients of the two 1x1 convs' input,
// weight and bias by 0.01, so the whole U-Net learns at 0.01x. Official key names:
// feature_net.*, offset_conv.p_conv.*, offset_conv.m_conv.*.
#pragma once

#include <memory>
#include <string>

#include "stereo/nn/blocks.h"
#include "stereo/refine/learned/unet.h"

namespace stereo::refine {

struct SelfReassemblyOptions {
  int nodes = 2;             // K, neighbours per pixel, 1..16
  int feature_channels = 64; // U-Net output channels, >= 1
  int unet_channels = 32;    // U-Net base width b (UNet), 1..64; official 32
  double grad_scale = 0.01;  // gradient factor of the offset / modulation convs (official 0.01)
  bool IsValid(std::string* error) const;
};

struct Reassembled {
  nn::Tensor value;       // same shape as the input value
  nn::Tensor offset;      // N x 2K x H x W, pixels
  nn::Tensor modulation;  // N x K x H x W, in (0, 1)
};

class SelfReassembly : public nn::Module {
 public:
  SelfReassembly(const SelfReassemblyOptions& options, nn::Rng* rng);  // throws InvalidArgument
  // image: N x 3 x H x W (the network's normalised left image, H, W multiples of 16);
  // value: N x C x H x W (C = D logits for CSR, 1 disparity plane for DSR).
  Reassembled Forward(const nn::Tensor& image, const nn::Tensor& value);
  // Offsets and modulation only (they depend on the image alone).
  Reassembled Predict(const nn::Tensor& image);
  const SelfReassemblyOptions& options() const { return options_; }

 private:
  SelfReassemblyOptions options_;
  std::shared_ptr<UNet> feature_net_;
  std::shared_ptr<nn::Module> offset_conv_;
  std::shared_ptr<nn::layers::Conv2d> p_conv_, m_conv_;
};

}  // namespace stereo::refine
