// The U-Net that predicts CSR / DSR offsets from the left image (official Lac-GwcNet U_Net_F_v2):
// encoder conv blocks 32-64-128-128-128 separated by 2x2 max-pooling, decoder stages of nearest
// 2x upsampling + conv3x3(bias) + BN + ReLU, concatenated with the encoder skip and a conv block,
// then a 1x1 conv (bias) to `out_channels` and ReLU at full resolution.
// `base_channels` b scales every width (b, 2b, 4b, 4b, 4b; official b = 32, about 2.3 M
// parameters with 64 output channels): the csr / dsr stages after classical ones use a narrow
// b = 8 so that their embedded weights stay small. Input height and width must be multiples of 16.
#pragma once

#include <memory>

#include "stereo/nn/blocks.h"

namespace stereo::refine {

class UNet : public nn::Module {
 public:
  UNet(int in_channels, int out_channels, nn::Rng* rng, int base_channels = 32);
  nn::Tensor Forward(const nn::Tensor& x) override;

 private:
  std::shared_ptr<nn::Module> conv1_, conv2_, conv3_, conv4_, conv5_;
  std::shared_ptr<nn::Module> up5_, up_conv5_, up4_, up_conv4_, up3_, up_conv3_, up2_, up_conv2_;
  std::shared_ptr<nn::layers::Conv2d> conv_1x1_;
};

}  // namespace stereo::refine
