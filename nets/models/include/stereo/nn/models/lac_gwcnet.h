// LaC + GwcNet (Liu et al., "Local Similarity Pattern and Cost Self-Reassembling for Deep Stereo
// Matching Networks", AAAI 2022), module for module as the official PyTorch implementation
// (SpadeLiu/Lac-GwcNet, class PSMNet in networks/stackhourglass.py) so that its state_dict keys
// load directly (feature_extraction.*, dres0..dres4, classif1..3, refine_module.*).
//
// Forward, as the paper's figure:
//   features   f_l, f_r = FeatureExtraction(left / right)      CF (+ LSP) -> 32 ch at 1/4
//   volume     ConcatCostVolume(f_l, f_r, D / 4)               64 ch x D/4 levels
//   aggregate  dres0, dres1 (+ residual), three hourglasses    heads 1..3 (1, 2 in training only)
//   head k     classif_k -> trilinear x4 (align_corners) -> logits D x H x W -> softmax
//              -> regression (unimodal +-5 window around the argmax, or the full soft-argmin)
//   refine     CSR: re-assemble head 3's logits, softmax, regression
//              DSR: re-assemble head 3's disparity; ConvNet: StereoDRNet-style residual
// Inputs are the preprocessed images (RGB in [0, 1], ImageNet mean / std) with H and W
// multiples of 16 (LacGwcNet::Infer pads and crops any size).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/models/gwcnet_features.h"
#include "stereo/refine/learned/convnet_refine.h"
#include "stereo/refine/learned/self_reassembly.h"

namespace stereo::nn::models {

enum class RefineMode { kNone, kConvNet, kDsr, kCsr };
const char* RefineModeName(RefineMode mode);  // "none", "convnet", "dsr", "csr"

struct LacGwcNetOptions {
  int max_disparity = 192;      // D, a multiple of 4 in 4..1024 (the volume has D / 4 levels)
  FeatureOptions features;      // LSP setting (default: full, 3x3 at dilations 1, 2, 4, 8, 4 ch)
  RefineMode refine = RefineMode::kCsr;
  int nodes = 2;                // CSR / DSR neighbours K, 1..16
  bool unimodal = true;         // regress over argmax +-5 (the paper's constraint) or all bins
  bool IsValid(std::string* error) const;
  int window() const { return unimodal ? 5 : 0; }
};

// Tensors a caller may want besides the disparity (all full resolution unless stated).
struct LacGwcNetOutput {
  std::vector<Tensor> logits;         // per computed head (3 in training, head 3 only in eval): N x D x H x W
  std::vector<Tensor> probabilities;  // softmax of each
  std::vector<Tensor> disparities;    // regression of each: N x H x W
  Tensor refined_logits;              // CSR: re-assembled logits (N x D x H x W)
  Tensor refined_probability;         // CSR: their softmax
  Tensor refined;                     // refined disparity (CSR / DSR / ConvNet), N x H x W
  Tensor offset, modulation;          // CSR / DSR sampling positions and weights
  Tensor disparity;                   // the final prediction: refined if any, else head 3
  // Inference without kept volumes (no logits or probabilities are returned then): the mass of
  // the last distribution's +-window around its peak (WindowMass): CSR's re-assembled one, else
  // head 3's (the one DSR / ConvNet refine).
  Tensor confidence;
  // Probed intermediates (filled when LacGwcNet::set_keep_intermediates(true)).
  Tensor left_feature, right_feature;  // N x 32 x H/4 x W/4
  std::vector<Tensor> left_lsp;        // the LSP maps of the left image per level
  Tensor head3_low;                    // classif3 output at 1/4: N x D/4 x H/4 x W/4
  // Convolution multiply-accumulates per part of the network, in forward order.
  std::vector<std::pair<std::string, int64_t>> macs;
};

class LacGwcNet : public Module {
 public:
  LacGwcNet(const LacGwcNetOptions& options, Rng* rng);  // throws InvalidArgument
  // left, right: N x 3 x H x W preprocessed, H and W multiples of 16. training() selects
  // the official training forward (all three heads) or the eval one (head 3 only).
  LacGwcNetOutput Run(const Tensor& left, const Tensor& right);
  // Eval-mode convenience for any size: pads bottom / right with zeros to multiples of 16,
  // runs, and crops the disparity (and logits when kept) back. Returns N x H x W.
  Tensor Infer(const Tensor& left, const Tensor& right);

  const LacGwcNetOptions& options() const { return options_; }
  void set_keep_intermediates(bool keep) { keep_intermediates_ = keep; }
  // Drop the full-resolution volumes from the output once the disparity is known (inference).
  // Without kept volumes an eval-mode NoGrad run never holds a whole full-resolution D x H x W
  // volume it can avoid: the head's upsampling, softmax and regression (and CSR's re-assembly,
  // softmax and regression) run a slab of output rows at a time, with the same values bit for bit.
  void set_keep_volumes(bool keep) { keep_volumes_ = keep; }
  // Rows per slab of that path; 0 (default) sizes slabs to about 32 MiB. For tests.
  void set_slab_rows(int64_t rows) { slab_rows_ = rows; }
  // Training forward: run the feature extraction, dres0 / dres1, the hourglasses and the
  // classifiers through Recompute (gradient checkpointing), keeping only each segment's input
  // until its backward. Same values and gradients, bit for bit; about one more forward of those
  // parts per step, for a far lower peak. Off: every activation stays until the backward sweep.
  void set_recompute(bool on) { recompute_ = on; }

 private:
  Tensor Head(int k, const Tensor& aggregated, int64_t h, int64_t w, LacGwcNetOutput* out);
  // True for an eval-mode NoGrad forward without kept volumes or intermediates: the slab path
  // (see set_keep_volumes) and activations handed over to in-place layers.
  bool LeanInference() const;
  // logits_rows(y0, y1): N x D x (y1 - y0) x W logits; softmax, regression and window mass of
  // each slab, assembled into out_disparity / out_confidence (N x H x W).
  void RegressInSlabs(int64_t n, int64_t h, int64_t w, const std::function<Tensor(int64_t, int64_t)>& logits_rows,
                      Tensor* out_disparity, Tensor* out_confidence) const;
  // f(input), through Recompute when set_recompute(true) and this is a recorded training forward.
  Tensor Segment(const char* name, const Tensor& input, const std::function<Tensor(const Tensor&)>& f) const;

  LacGwcNetOptions options_;
  bool keep_intermediates_ = false;
  bool keep_volumes_ = true;
  bool recompute_ = false;
  int64_t slab_rows_ = 0;
  std::shared_ptr<FeatureExtraction> features_;
  std::shared_ptr<Module> dres0_, dres1_, dres2_, dres3_, dres4_;
  std::shared_ptr<Module> classif_[3];
  std::shared_ptr<refine::SelfReassembly> reassembly_;
  std::shared_ptr<refine::ConvNetRefinement> convnet_;
};

// A left / right pair zero-padded at the bottom and right to multiples of 16 (what
// LacGwcNet::Run needs), and the crop of an N x H x W map back to the original size.
struct PaddedPair {
  Tensor left, right;
  int64_t height = 0, width = 0;  // the original size
  Tensor Crop(const Tensor& map) const;
};
PaddedPair PadToMultipleOf16(const Tensor& left, const Tensor& right);

// Preprocessing of the official test scripts: 8-bit RGB (interleaved, row-major, H x W x 3)
// -> [0, 1] -> (x - ImageNet mean) / std, planar 1 x 3 x H x W float32.
Tensor PreprocessRgb8(const uint8_t* rgb, int64_t height, int64_t width, int64_t row_stride_bytes);

}  // namespace stereo::nn::models
