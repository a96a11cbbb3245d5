// The LSP block of LaC (Local Similarity Pattern, AAAI 2022, Eq. 1) as nn modules.
//
// For a feature map x (N x C x H x W) and each dilation r of the list, the pattern of a pixel is
// the cosine similarity of its L2-normalised feature with its k*k - 1 neighbours at offsets
// r * (i - k/2, j - k/2) (row-major, centre left out, zero outside the image), negatives set to
// 0: ReLU(nn::LspAffinity(x, k, r)). Each dilation's pattern goes through its own 1x1
// conv-BN-ReLU to `channels` maps, and the results are concatenated in dilation order.
//
// Official names (Lac-GwcNet StructureFeature): sfc_conv1 .. sfc_convN, each
// Sequential(Sequential(Conv2d(k*k-1, channels, 1, bias=False), BatchNorm2d), ReLU).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/blocks.h"
#include "stereo/nn/module.h"

namespace stereo::lsp {

struct LspOptions {
  int kernel = 3;                      // odd window size k >= 3 (k * k - 1 neighbours)
  std::vector<int> dilations{1, 2, 4, 8};  // each >= 1, at least one
  int channels = 4;                    // output maps per dilation, >= 1
  bool IsValid(std::string* error) const;
  int output_channels() const { return channels * static_cast<int>(dilations.size()); }
};

// ReLU(LspAffinity(x, kernel, dilation)): N x (k*k - 1) x H x W.
nn::Tensor LocalSimilarityPattern(const nn::Tensor& x, int kernel, int dilation);

// Parses "1,2,4,8" (also ':' or '/' separated) into dilations; throws InvalidArgument.
std::vector<int> ParseDilations(const std::string& text);
std::string FormatDilations(const std::vector<int>& dilations);

class StructureFeature : public nn::Module {
 public:
  StructureFeature(const LspOptions& options, nn::Rng* rng);  // throws InvalidArgument
  nn::Tensor Forward(const nn::Tensor& x) override;
  const LspOptions& options() const { return options_; }

 private:
  LspOptions options_;
  std::vector<std::shared_ptr<nn::Sequential>> convs_;
};

// The embedding the full setting puts in front of StructureFeature: 3x3 conv-BN-ReLU then a 1x1
// conv (no bias), `in` -> `out` channels (official embedding_l2/l3/l4: 64 -> 64, 128 -> 64).
std::shared_ptr<nn::Sequential> MakeLspEmbedding(int in, int mid, int out, nn::Rng* rng);

}  // namespace stereo::lsp
