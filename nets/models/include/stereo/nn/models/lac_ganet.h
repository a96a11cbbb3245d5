// LaC + GA-Net-deep: the LaC plug-ins (Liu et al., AAAI 2022) on the paper's second base network.
// No public implementation exists (../shared/ganet_reference.md section 7); this is our build,
// following the paper and the LaC author's one hint (SpadeLiu/Lac-GwcNet#12: "to apply CSR on
// GANet, remove the LGA layers").
//
// Forward, as the paper's figure:
//   features  GANet-deep's feature net; its three 32-ch maps at 1/3 (conv_start, first and
//             second hourglass) are the levels of the full multi-level LSP setting
//   LSP       per level: detach -> embedding (3x3 conv-BN-ReLU 32 -> 64, 1x1 -> 64) ->
//             StructureFeature (4 maps per dilation); the 3 x 16 maps are fused by a 1x1
//             conv-BN-ReLU (lsp_fuse) to `lsp_fused_channels` and concatenated with conv_x /
//             conv_y before the concatenation volume (GanetDeepOptions::extra_volume_channels)
//   aggregate GANet-deep's guidance, 3-D hourglass with 7 SGA blocks and heads disp0 / disp1
//   CSR       on the final cost (N = 2): logits = -cost, re-assembled (nn::CostReassemble),
//             softmax, regression over argmax +-5 (unimodal) -- instead of DispAgg's
//             LGA2 -> softmin -> LGA2 -> L1-normalise, whose signed L1-normalised filters make
//             the distribution negative and the cross-entropy NaN (tests/lac/lac_ganet_test.cc)
// With lsp = none and refine = none the network is exactly GanetDeep (official names and
// outputs, including the LGA head), so official GANet-deep checkpoints load into it.
//
// Keys: GanetDeep's (conv_start.*, feature.*, guidance.*, cost_agg.*, ...) at the top level, then
// embedding_l1..3.*, to_sf_l1..3.*, lsp_fuse.* and refine_module.* (LaC's SelfReassembly names).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/models/ganet_deep.h"
#include "stereo/nn/models/gwcnet_features.h"
#include "stereo/nn/models/lac_gwcnet.h"

namespace stereo::nn::models {

// Parameters of LacGanet with the default options (LSP full, CSR N = 2, maxdisp 192): GANet-deep's
// 6,580,112 - the two LGA filter heads (26,272) + the LSP branch and the wider conv_start
// (96,896) + CSR (2,293,318, the same module as LaC-GwcNet's refine_module). tests/lac/lac_ganet_test.cc.
inline constexpr int64_t kLacGanetParameters = 8944054;

struct LacGanetOptions {
  int max_disparity = 192;             // a multiple of 12 in [12, 384]; maxdisp + 1 disparity bins
  LspMode lsp = LspMode::kFull;        // kNone or kFull (the three 1/3 levels of the feature net)
  lsp::LspOptions lsp_options;         // window, dilations, maps per dilation
  int lsp_fused_channels = 16;         // 1..256: LSP channels per view that enter the volume
  RefineMode refine = RefineMode::kCsr;  // kNone (GANet's LGA head) or kCsr
  int nodes = 2;                       // CSR neighbours N, 1..16
  bool unimodal = true;                // softmax heads regress over argmax +-5; adds the CE loss
  SgaBackward sga_backward = SgaBackward::kExact;  // kOfficial reproduces official training
  uint64_t seed = 42;                  // weight initialisation
  bool IsValid(std::string* error) const;
  int window() const { return unimodal ? 5 : 0; }
  GanetDeepOptions ToGanetOptions() const;
};

struct LacGanetOutput {
  std::vector<Tensor> probabilities;  // training: disp0, disp1 softmin distributions, then the final
  std::vector<Tensor> disparities;    // training: disp0, disp1, then the final; eval: the final only
  Tensor cost;                        // final cost before CSR / LGA: N x (maxdisp + 1) x H x W
  Tensor probability;                 // final distribution (CSR: softmax; LGA head: signed)
  Tensor disparity;                   // the prediction, N x H x W
  Tensor offset, modulation;          // CSR sampling positions and weights
  std::vector<Tensor> left_lsp;       // the left view's LSP maps per level (N x 16 x H/3 x W/3)
  std::vector<std::pair<std::string, int64_t>> macs;  // convolution MACs per part, forward order
};

// Losses. With unimodal: mu * (0.2 SL1(d0) + 0.6 SL1(d1) + 1.0 SL1(final)) + the same weights x
// Laplacian cross-entropy (b = 2) of the valid distributions (the LGA head's signed one is left
// out); without: GANet's 0.2 / 0.6 / 1.0 smooth-L1. Valid pixels: finite 0 <= gt < maxdisp.
struct LacGanetLoss {
  std::vector<Tensor> smooth_l1, cross_entropy;
  Tensor total;
};

class LacGanet : public Module {
 public:
  explicit LacGanet(const LacGanetOptions& options);  // throws InvalidArgument
  // left, right: N x 3 x H x W normalised (GanetNormalize), H and W multiples of 48.
  LacGanetOutput Run(const Tensor& left, const Tensor& right);
  // `out` of a training-mode Run; gt: N x H x W pixels.
  LacGanetLoss Loss(const LacGanetOutput& out, const Tensor& gt, double mu = 0.1, double laplace_scale = 2.0) const;
  const LacGanetOptions& options() const { return options_; }
  const GanetDeep& ganet() const { return *ganet_; }

 private:
  Tensor VolumeFeatures(const GanetFeatureLevels& levels, std::vector<Tensor>* lsp_maps);

  LacGanetOptions options_;
  std::shared_ptr<GanetDeep> ganet_;
  std::vector<std::shared_ptr<Module>> embeddings_;
  std::vector<std::shared_ptr<lsp::StructureFeature>> structure_;
  std::shared_ptr<Module> fuse_;
  std::shared_ptr<refine::SelfReassembly> reassembly_;
};

}  // namespace stereo::nn::models
