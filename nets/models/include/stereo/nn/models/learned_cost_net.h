// The descriptor network of the `learned_cost` stage (the MC-CNN idea, Zbontar & LeCun 2016,
// with LaC's Local Similarity Pattern on top of the features):
//
//   f = conv3x3(3 -> C) ReLU, (layers - 2) x [conv3x3(C -> C) ReLU], conv3x3(C -> C)   (full res)
//   s_r = ReLU(LspAffinity(f, 3, r)) for every LSP dilation r                    8 maps each
//   descriptor = L2Normalize(concat(L2Normalize(f), lsp_weight / sqrt(8 R) * s_1 .. s_R))
//
// so every pixel gets a unit vector of C + 8 R entries and the matching cost of left pixel x at
// disparity d is 1 - <desc_L(x), desc_R(x - d)>, the cosine distance, in [0, 2]. The LSP part
// describes the local structure of the features (similar to a soft Census on learned features);
// its 1 / sqrt(8 R) keeps its weight independent of the number of dilations. Zero padding at
// the borders. Input: N x 3 x H x W preprocessed like every network of the toolkit
// (ImageToNetworkInput: RGB, ImageNet mean / std). Parameter names: conv0 .. conv{layers-1}.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/layers.h"
#include "stereo/nn/module.h"

namespace stereo::nn::models {

struct LearnedCostNetOptions {
  int layers = 4;                   // 3x3 conv layers, 2..8 (receptive field 2 * layers + 1)
  int channels = 64;                // feature channels of every layer, 4..256
  std::vector<int> dilations{1, 2};  // LSP dilations on the last features, each 1..16; empty: none
  double lsp_weight = 1.0;          // weight of the LSP part in the descriptor, >= 0
  bool IsValid(std::string* error) const;
  int descriptor_channels() const { return channels + 8 * static_cast<int>(dilations.size()); }
};

class LearnedCostNet : public Module {
 public:
  LearnedCostNet(const LearnedCostNetOptions& options, Rng* rng);  // throws InvalidArgument
  // N x 3 x H x W -> N x descriptor_channels() x H x W, unit L2 norm over dim 1.
  Tensor Forward(const Tensor& image) override;
  const LearnedCostNetOptions& options() const { return options_; }

 private:
  LearnedCostNetOptions options_;
  std::vector<std::shared_ptr<layers::Conv2d>> convs_;
};

// The cosine similarity volume of unit descriptors: N x D x H x W with
// out[n, d, y, x] = <left[n, :, y, x], right[n, :, y, x - d]> for x >= d, 0 for x < d.
// Differentiable in both (GroupCorrelationVolume with one group, times the channel count).
Tensor CosineVolume(const Tensor& left, const Tensor& right, int num_disparities);

}  // namespace stereo::nn::models
