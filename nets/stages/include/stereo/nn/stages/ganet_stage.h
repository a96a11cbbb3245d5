// Stages "ganet_deep" and "lac_ganet": GA-Net-deep and LaC + GA-Net-deep (nets/models/lac_ganet.h)
// as pipeline stages. Both take the same options and differ only in their defaults:
//   ganet_deep(weights=w.safetensors)     lsp=none, refine=none, unimodal=false: the official
//                                         network (official key names, so converted official
//                                         checkpoints import directly)
//   lac_ganet(weights=w.safetensors)      lsp=full, refine=csr, n=2, unimodal=true
// Preprocessing is the official test code's: per-image normalisation, the image at the
// bottom-right of a zero canvas whose sides are multiples of 48, the prediction cropped back.
// The network is built and its weights loaded on the first Run.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"
#include "stereo/nn/models/lac_ganet.h"

namespace stereo::nn {

// The defaults are lac_ganet's; GanetDeepStageOptions switches LSP, CSR and unimodal off.
struct GanetStageOptions {
  models::LspMode lsp = models::LspMode::kFull;          // none | full
  models::RefineMode refine = models::RefineMode::kCsr;  // none (the LGA head) | csr
  int nodes = 2;                   // CSR neighbours N, 1..16
  bool unimodal = true;            // regress over argmax +-5 (true) or all bins (false)
  int max_disparity = 192;         // network range [0, maxdisp], a multiple of 12 in 12..384
  int lsp_window = 3;              // LSP window k (odd, >= 3)
  std::string dilations = "1,2,4,8";  // LSP dilations
  int lsp_channels = 4;            // LSP maps per dilation, >= 1
  int lsp_fused = 16;              // LSP channels per view entering the cost volume, 1..256
  SgaBackward sga_backward = SgaBackward::kExact;  // training only: exact | official
  std::string weights;             // safetensors file (required to run)
  bool cost = false;               // also write the final distribution to frame.cost
  bool IsValid(std::string* error) const;
  models::LacGanetOptions ToModelOptions() const;  // throws InvalidArgument (bad dilations)
};

template <bool kLac>
struct GanetStageOptionsFor : GanetStageOptions {
  GanetStageOptionsFor();
  static OptionsSchema<GanetStageOptionsFor> Schema();
  static const char* StageName() { return kLac ? "lac_ganet" : "ganet_deep"; }
};
using GanetDeepStageOptions = GanetStageOptionsFor<false>;
using LacGanetStageOptions = GanetStageOptionsFor<true>;

class GanetStage : public Stage {
 public:
  explicit GanetStage(const GanetDeepStageOptions& options) : name_("ganet_deep"), options_(options) {}
  explicit GanetStage(const LacGanetStageOptions& options) : name_("lac_ganet"), options_(options) {}
  std::string_view name() const override { return name_; }
  StageKind kind() const override { return StageKind::kCost; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override {
    return kFieldDisparity | kFieldConfidence | (options_.cost ? kFieldCost : 0u);
  }
  void Run(const Context& context, StereoFrame* frame) const override;
  // Bytes of the largest activations of one inference at width x height (an estimate).
  size_t EstimatePeakBytes(int width, int height) const;

 private:
  models::LacGanet& Network() const;  // builds and loads on first use (thread-safe)

  std::string name_;
  GanetStageOptions options_;
  mutable std::mutex mutex_;
  mutable std::unique_ptr<models::LacGanet> network_;
};

// Loads `path` into `net`, accepting DataParallel's "module." prefix (official checkpoints) and
// files without BN num_batches_tracked. Throws IoError / FormatError for the file and
// InvalidArgument naming `stage_name`, the file and every missing, unexpected or wrong-shaped key.
void LoadGanetWeights(const std::string& path, const std::string& stage_name, models::LacGanet* net);

// "ganet_deep(lsp=...,...)" with every option but weights and cost (logs, checkpoints).
std::string CanonicalGanetSpec(const std::string& stage_name, const GanetStageOptions& options);

}  // namespace stereo::nn
