// GA-Net-deep (Zhang et al., "GA-Net: Guided Aggregation Net for End-to-end Stereo Matching",
// CVPR 2019) as the official code builds it (feihuzhang/GANet@0d9d94f, models/GANet_deep.py),
// with the official module names, so an official checkpoint (converted to safetensors, keys
// with the "module." prefix stripped) loads with LoadStateDict directly. Spec:
// ../shared/ganet_reference.md.
//
// The forward pass, as in the paper's figure:
//   g    = conv_start(L)                                  full-resolution guidance features
//   fL   = feature(L), fR = feature(R)                    shared 2-D hourglass, 32 ch at 1/3
//   cv   = concat volume [conv_x(fL) | conv_y(fR)]       N x 64 x (maxdisp/3 + 1) x H/3 x W/3
//   g    = guidance([g, bn_relu(up3(conv_refine(fL)))])  SGA weights (7 sets) + LGA filters (2)
//   cost = cost_agg(cv, g)                                3-D hourglass with 7 SGA blocks
//   disp = regression(normalise(LGA2(softmin(LGA2(cost)))))
// In training three disparities come back (after sga1, sga2 and the final block; the loss
// weights are 0.2 / 0.6 / 1.0, kGanetLossWeights); in eval only the last.
//
// Hooks for LaC (LSP + CSR, models/lac_ganet.h): `extra_volume_channels` widens the volume by that
// many channels per view, filled from the `extra_left` / `extra_right` feature maps given to
// Forward or computed by a VolumeFeatureHook from the feature net's 1/3-resolution levels
// (concatenated after conv_x / conv_y, before the volume); GanetOutputs::cost exposes the final
// cost at full resolution before the LGA stage, and `lga = false` drops that stage (and the LGA
// filter heads) so a CSR head can replace it.
//
// Input: N x 3 x H x W images normalised per image and channel (GanetNormalize), H and W
// multiples of 48 (GanetPadToMultiple pads bottom-right aligned with zeros, as the official test
// code does). The cost volume is allocated at 1/3 resolution: about
// 4 * 64 * (maxdisp/3 + 1) * H * W / 9 bytes in float32.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/module.h"
#include "stereo/nn/ops_guided.h"

namespace stereo::nn::models {

inline constexpr std::array<double, 3> kGanetLossWeights{0.2, 0.6, 1.0};
// Parameters of the official GANet(maxdisp=192), counted from its code (including the unused
// cost_agg.deconv0b, whose 6,560 parameters the official checkpoints carry).
inline constexpr int64_t kGanetDeepParameters = 6580112;

struct GanetDeepOptions {
  int max_disparity = 192;          // maxdisp, a multiple of 12 in [12, 384]; D = maxdisp/3 + 1 planes at 1/3
  DType dtype = DType::kF32;        // of the parameters and activations (F64 for reference checks)
  SgaBackward sga_backward = SgaBackward::kExact;  // kOfficial reproduces official training
  int extra_volume_channels = 0;    // >= 0; per view, appended to the 32 volume channels (LaC's LSP)
  bool lga = true;                  // the official final LGA head; false: softmin regression of the cost,
                                    // and guidance.weight_lg1/2 are not built
  uint64_t seed = 42;               // weight initialisation (kaiming normal, fan_out, as the official code)
  bool IsValid(std::string* error) const;
};

struct GanetOutputs {
  Tensor disp0, disp1;  // N x H x W, training only (undefined in eval)
  Tensor prob0, prob1;  // their softmin distributions, N x (maxdisp + 1) x H x W (training only)
  Tensor disp2;         // N x H x W, the final disparity (pixels)
  Tensor cost;          // N x (maxdisp + 1) x H x W: the final cost logits before LGA (lower = better)
  // The distribution disp2 regresses: with lga, L1-normalise(LGA2(softmin(LGA2(cost)))), which is
  // signed for signed filters (so its cross-entropy can be NaN); without, softmin(cost).
  Tensor distribution;
  // Convolution multiply-accumulates per part, in forward order (filled when a MacCounter is alive).
  std::vector<std::pair<std::string, int64_t>> macs;
};

// The feature net's three 32-channel maps at 1/3 resolution of one view, shallow to deep:
// conv_start's output, the first hourglass's (deconv1a) and the final feature (deconv1b).
using GanetFeatureLevels = std::array<Tensor, 3>;
// Returns the view's N x extra_volume_channels x H/3 x W/3 extra volume features.
using VolumeFeatureHook = std::function<Tensor(const GanetFeatureLevels& levels)>;

class GanetDeep : public Module {
 public:
  explicit GanetDeep(const GanetDeepOptions& options = {});  // throws InvalidArgument on bad options

  // left, right: N x 3 x H x W; extra_left/right: N x extra_volume_channels x H/3 x W/3 or
  // undefined when extra_volume_channels == 0. Throws InvalidArgument naming the sizes when H or W
  // is not a multiple of 48 or the shapes disagree.
  GanetOutputs Forward(const Tensor& left, const Tensor& right, const Tensor& extra_left = {},
                       const Tensor& extra_right = {});
  // The same with the extra features computed per view (left first) by `hook`.
  GanetOutputs Forward(const Tensor& left, const Tensor& right, const VolumeFeatureHook& hook);

  // 0.2 / 0.6 / 1.0 masked smooth-L1 of the three training outputs against gt (N x H x W, any
  // float dtype); valid = gt < max_disparity (NaN is invalid), as train.py. Needs disp0 and disp1,
  // i.e. a Forward in training mode.
  Tensor Loss(const GanetOutputs& out, const Tensor& gt) const;

  const GanetDeepOptions& options() const { return options_; }

 private:
  GanetOutputs Run(const Tensor& left, const Tensor& right, const Tensor* extra_left, const Tensor* extra_right,
                   const VolumeFeatureHook* hook);
  void CheckInputs(const Tensor& left, const Tensor& right) const;
  void CheckExtra(const Tensor& extra, const Tensor& left) const;

  GanetDeepOptions options_;
  struct Parts;
  std::shared_ptr<Parts> parts_;
};

// (v - mean) / std per image and channel over the whole image (np.std, ddof = 0), as the official
// dataset and predict code; image: N x 3 x H x W.
Tensor GanetNormalize(const Tensor& image);
// Places each image at the bottom-right of a zero canvas whose sides are the next multiples of
// `multiple` (predict.py); *pad_top / *pad_left receive the padding so the output can be cropped.
Tensor GanetPadToMultiple(const Tensor& image, int multiple, int64_t* pad_top, int64_t* pad_left);

}  // namespace stereo::nn::models
