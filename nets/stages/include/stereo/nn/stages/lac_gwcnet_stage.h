// Stage "lac_gwcnet": the LaC + GwcNet network (nets/models/lac_gwcnet.h) as an ordinary
// pipeline stage: reads the images, writes the disparity (and, with cost=true, the final
// distribution as a probability volume).
//
// The network is built and its weights are loaded on the first Run, not when the stage is
// created, so listing presets or validating a spec never allocates the 9.4M parameters. Every
// option combination of the paper's Table 3 is a spec, e.g.
//   lac_gwcnet(weights=w.safetensors)                       LSP full + CSR (N = 2) + unimodal
//   lac_gwcnet(lsp=none,refine=none,unimodal=false,weights=b.safetensors)   the GwcNet baseline
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"
#include "stereo/nn/models/lac_gwcnet.h"

namespace stereo::nn {

struct LacGwcNetStageOptions {
  // Units, ranges and meaning of each field: Schema() (lac_gwcnet_stage.cc), printed by
  // `stereo stages lac_gwcnet`. IsValid adds the network's own rules (maxdisp a multiple of 4,
  // parseable dilations).
  models::LspMode lsp = models::LspMode::kFull;
  models::RefineMode refine = models::RefineMode::kCsr;
  int nodes = 2;
  bool unimodal = true;
  int max_disparity = 192;
  int lsp_window = 3;
  std::string dilations = "1,2,4,8";  // ss uses 1 only
  int lsp_channels = 4;
  std::string weights;  // required to run
  bool cost = false;
  bool IsValid(std::string* error) const;
  models::LacGwcNetOptions ToModelOptions() const;  // throws InvalidArgument (bad dilations)
  static OptionsSchema<LacGwcNetStageOptions> Schema();
};

class LacGwcNetStage : public RegisteredStage<LacGwcNetStage, LacGwcNetStageOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "lac_gwcnet", StageKind::kCost,
      "LaC + GwcNet network (LSP + cost self-reassembling, AAAI 2022); needs weights=FILE"};
  explicit LacGwcNetStage(const LacGwcNetStageOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override {
    return kFieldDisparity | kFieldConfidence | (options_.cost ? kFieldCost : 0u);
  }
  void Run(const Context& context, StereoFrame* frame) const override;

  // Bytes of the largest activations one inference at width x height holds at once (an
  // estimate from the model's shapes, used for --max-memory).
  size_t EstimatePeakBytes(int width, int height) const;

 private:
  models::LacGwcNet& Network() const;  // builds and loads on first use (thread-safe)

  LacGwcNetStageOptions options_;
  mutable std::mutex mutex_;
  mutable std::unique_ptr<models::LacGwcNet> network_;
};

// Loads `path` into `net`, accepting DataParallel's "module." prefix; a model without refinement
// ignores the file's refine_module.* entries. Throws IoError / FormatError for the file and
// InvalidArgument listing every missing, unexpected and wrong-shaped key.
void LoadLacWeights(const std::string& path, models::LacGwcNet* net);

}  // namespace stereo::nn
