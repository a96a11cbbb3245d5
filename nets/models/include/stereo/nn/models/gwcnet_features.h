// The PSMNet / GwcNet feature extractor of LaC-GwcNet with the optional LSP branch.
//
//   firstconv: 3 conv-BN-ReLU (32 ch, the first with stride 2)          1/2
//   layer1: 3 basic blocks, 32 ch; layer2: 16 blocks, 64 ch, stride 2   1/4
//   layer3: 3 blocks, 128 ch; layer4: 3 blocks, 128 ch, dilation 2
//   CF = concat(layer2, layer3, layer4) = 320 ch
//   LSP (optional, see LspMode) concatenated after CF
//   lastconv: conv-BN-ReLU to 128, then 1x1 to 32 ch (the cost-volume feature)
// Basic blocks have no ReLU after the residual addition (as the official code).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "stereo/lsp/lsp_block.h"
#include "stereo/nn/blocks.h"

namespace stereo::nn::models {

enum class LspMode {
  kNone,    // CF only (the GwcNet baseline)
  kSingle,  // SS: the full setting with dilation 1 only
  kFused,   // SL: one LSP of an embedding of the fused 320-ch CF (conv-BN-ReLU 320 -> 128, 1x1)
  kFull,    // F: separate LSPs of detached layer2 / layer3 / layer4 embeddings (official 'separate')
};
const char* LspModeName(LspMode mode);  // "none", "ss", "sl", "full"

struct FeatureOptions {
  LspMode lsp = LspMode::kFull;
  lsp::LspOptions lsp_options;  // window, dilations (kSingle uses {1}), channels per dilation
  bool IsValid(std::string* error) const;
  int lsp_channels() const;     // channels the LSP branch adds to CF (0 for kNone)
};

struct FeatureOutput {
  Tensor feature;                 // N x 32 x H/4 x W/4
  std::vector<Tensor> lsp_parts;  // the LSP maps per level (layer2, layer3, layer4 or fused)
};

class FeatureExtraction : public Module {
 public:
  FeatureExtraction(const FeatureOptions& options, Rng* rng);  // throws InvalidArgument
  FeatureOutput Extract(const Tensor& image);
  Tensor Forward(const Tensor& image) override { return Extract(image).feature; }

 private:
  std::shared_ptr<Sequential> MakeLayer(int planes, int blocks, int stride, int dilation, Rng* rng);

  FeatureOptions options_;
  int inplanes_ = 32;
  std::shared_ptr<Module> firstconv_, layer1_, layer2_, layer3_, layer4_, lastconv_;
  std::vector<std::shared_ptr<Module>> embeddings_;
  std::vector<std::shared_ptr<lsp::StructureFeature>> structure_;
};

}  // namespace stereo::nn::models
