// Stages "dsr" and "csr": LaC's self-reassembling refinements (Eqs. 2-4) after classical stages.
// A small U-Net (refine::SelfReassembly, narrow: unet width `width`) predicts from the left
// image K neighbour positions and weights per pixel; the stage re-assembles
//
//   dsr   the disparity:  d'(p) = sum_k m_k d(p + o_k) / sum_k m_k     (e.g. after `sgm > wta > fill`)
//   csr   the logits volume of `to_logits` (softmax of -cost / T is the distribution), every
//         disparity level with the same neighbours: l'(p, d) = sum_k m_k l(p + o_k, d) / sum_k m_k
//         (`census > sgm > to_logits(t=T) > csr > regress`)
//
// Any image size (the image and the value are padded to multiples of 16 by edge replication
// and cropped back) and any disparity range (csr treats the levels as channels). dsr: invalid
// (NaN) input pixels are filled from the nearest valid pixel of their row before sampling and
// stay invalid in the output; the confidence is dropped. csr: the volume must be float32 logits
// (to_logits) with finite values.
//
// Weights: weights=FILE (safetensors, the SelfReassembly keys feature_net.*, offset_conv.*) or,
// when empty, the weights compiled into the library (nets/stages/weights/dsr.safetensors,
// csr.safetensors; trained by configs/sgm_dsr.yaml, configs/sgm_csr.yaml; presets sgm+dsr,
// sgm+csr). The module is built and loaded on the stage's first run. With
// Context::keep_sampling the stage also writes StereoFrame::sampling (the neighbours, for pictures).
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "stereo/core/context.h"
#include "stereo/core/frame.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"
#include "stereo/nn/tensor.h"
#include "stereo/refine/learned/self_reassembly.h"

namespace stereo::nn {

struct SelfReassemblyStageOptions {
  int nodes = 4;        // K neighbours per pixel, 1..16 (must match the weights)
  int width = 8;        // U-Net base width b, 2..32 (official 32); features 2b (must match the weights)
  std::string weights;  // safetensors file; empty = the embedded default weights
  static OptionsSchema<SelfReassemblyStageOptions> Schema();
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
  refine::SelfReassemblyOptions ToModuleOptions() const;
};

enum class ReassemblyTarget { kDisparity, kLogits };  // dsr, csr
const char* ReassemblyStageName(ReassemblyTarget target);  // "dsr", "csr"

// The embedded default weights of each stage (empty in a build without them).
const std::string& EmbeddedDsrWeights();
const std::string& EmbeddedCsrWeights();

// Builds the module of `options` and loads its weights (file, or the stage's embedded ones);
// eval mode. Throws IoError / FormatError for the file, InvalidArgument naming the stage, the
// source and every missing, unexpected or wrong-shaped key when the weights do not fit.
std::unique_ptr<refine::SelfReassembly> LoadSelfReassembly(ReassemblyTarget target,
                                                           const SelfReassemblyStageOptions& options);

// The planar value a stage re-assembles, 1 x C x H x W float32: dsr the disparity (NaN filled
// from the nearest valid pixel of the row; all-invalid rows become 0), csr the logits volume
// transposed to disparity-major. Throws InvalidArgument for a missing or mismatched field.
Tensor ReassemblyValue(ReassemblyTarget target, const StereoFrame& frame);

// Runs `module` (no gradient) on the frame's left image and `value` (1 x C x H x W, the frame's
// size): pads both to multiples of 16 by edge replication, re-assembles, crops. With `sampling`
// also writes frame->sampling. Returns 1 x C x H x W.
Tensor Reassemble(refine::SelfReassembly& module, const Tensor& value, bool sampling, StereoFrame* frame);

class SelfReassemblyStage : public Stage {
 public:
  SelfReassemblyStage(ReassemblyTarget target, const SelfReassemblyStageOptions& options)
      : target_(target), options_(options) {}
  FieldSet inputs() const override;
  FieldSet outputs() const override;
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  refine::SelfReassembly& Module() const;  // built and loaded on first use (thread-safe)

  ReassemblyTarget target_;
  SelfReassemblyStageOptions options_;
  mutable std::mutex mutex_;
  mutable std::unique_ptr<refine::SelfReassembly> module_;
};

class DsrStage : public SelfReassemblyStage {
 public:
  using Options = SelfReassemblyStageOptions;
  explicit DsrStage(const Options& options) : SelfReassemblyStage(ReassemblyTarget::kDisparity, options) {}
  std::string_view name() const override { return "dsr"; }
  StageKind kind() const override { return StageKind::kRefinement; }
};

class CsrStage : public SelfReassemblyStage {
 public:
  using Options = SelfReassemblyStageOptions;
  explicit CsrStage(const Options& options) : SelfReassemblyStage(ReassemblyTarget::kLogits, options) {}
  std::string_view name() const override { return "csr"; }
  StageKind kind() const override { return StageKind::kAggregation; }
};

}  // namespace stereo::nn
