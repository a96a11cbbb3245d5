// LaC + GA-Net-deep: GanetDeep with the LSP volume features and CSR in place of the LGA head.
#include "stereo/nn/models/lac_ganet.h"

#include <cmath>

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {

bool LacGanetOptions::IsValid(std::string* error) const {
  std::string e;
  if (lsp != LspMode::kNone && lsp != LspMode::kFull) {
    e = std::string("lsp must be none or full for GA-Net (got ") + LspModeName(lsp) + ")";
  } else if (refine != RefineMode::kNone && refine != RefineMode::kCsr) {
    e = std::string("refine must be none or csr for GA-Net (got ") + RefineModeName(refine) + ")";
  } else if (refine == RefineMode::kCsr && (nodes < 1 || nodes > 16)) {
    e = "n (CSR neighbours) must be in 1..16 (got " + std::to_string(nodes) + ")";
  } else if (lsp != LspMode::kNone && (lsp_fused_channels < 1 || lsp_fused_channels > 256)) {
    e = "lsp_fused_channels must be in 1..256 (got " + std::to_string(lsp_fused_channels) + ")";
  } else if (lsp != LspMode::kNone && !lsp_options.IsValid(&e)) {
    e = "LSP: " + e;
  }
  if (e.empty()) ToGanetOptions().IsValid(&e);
  if (!e.empty() && error != nullptr) *error = e;
  return e.empty();
}

GanetDeepOptions LacGanetOptions::ToGanetOptions() const {
  GanetDeepOptions o;
  o.max_disparity = max_disparity;
  o.sga_backward = sga_backward;
  o.extra_volume_channels = lsp == LspMode::kNone ? 0 : lsp_fused_channels;
  o.lga = refine == RefineMode::kNone;
  o.seed = seed;
  return o;
}

LacGanet::LacGanet(const LacGanetOptions& options) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("LacGanet: " + error);
  ganet_ = std::make_shared<GanetDeep>(options.ToGanetOptions());
  // GanetDeep's parts under their official top-level names (GanetDeep itself holds no tensors).
  for (const auto& [name, child] : ganet_->children()) RegisterModule(name, child);
  Rng rng(options.seed + 1);
  if (options.lsp != LspMode::kNone) {
    for (int level = 0; level < 3; ++level) {
      const std::string suffix = "_l" + std::to_string(level + 1);
      embeddings_.push_back(RegisterModule("embedding" + suffix, lsp::MakeLspEmbedding(32, 64, 64, &rng)));
      structure_.push_back(
          RegisterModule("to_sf" + suffix, std::make_shared<lsp::StructureFeature>(options.lsp_options, &rng)));
    }
    auto fuse = std::make_shared<Sequential>();
    fuse->Add(ConvBn2d(3 * options.lsp_options.output_channels(), options.lsp_fused_channels, 1, 1, 0, 1, &rng));
    fuse->Add(MakeRelu());
    fuse_ = RegisterModule("lsp_fuse", fuse);
  }
  if (options.refine == RefineMode::kCsr) {
    refine::SelfReassemblyOptions r;
    r.nodes = options.nodes;
    reassembly_ = RegisterModule("refine_module", std::make_shared<refine::SelfReassembly>(r, &rng));
  }
}

Tensor LacGanet::VolumeFeatures(const GanetFeatureLevels& levels, std::vector<Tensor>* lsp_maps) {
  std::vector<Tensor> maps;
  // As LaC's full setting: the LSP branch reads detached features and sends no gradient back.
  for (int level = 0; level < 3; ++level) {
    maps.push_back(structure_[level]->Forward(embeddings_[level]->Forward(levels[level].Detach())));
  }
  if (lsp_maps != nullptr) *lsp_maps = maps;
  return fuse_->Forward(Concat(maps, 1));
}

LacGanetOutput LacGanet::Run(const Tensor& left, const Tensor& right) {
  LacGanetOutput out;
  refine::Reassembled sampling;
  int64_t csr_macs = 0;
  if (reassembly_ != nullptr) {
    MacCounter macs;
    if (left.dim() == 4 && left.size(2) % 48 == 0 && left.size(3) % 48 == 0) sampling = reassembly_->Predict(left);
    csr_macs = macs.macs();
  }
  GanetOutputs g;
  if (fuse_ != nullptr) {
    bool first_view = true;
    g = ganet_->Forward(left, right, [&](const GanetFeatureLevels& levels) {
      const Tensor f = VolumeFeatures(levels, first_view ? &out.left_lsp : nullptr);
      first_view = false;
      return f;
    });
  } else {
    g = ganet_->Forward(left, right);
  }
  out.macs = g.macs;
  const int window = options_.window();
  if (g.prob0.defined()) {
    out.probabilities = {g.prob0, g.prob1};
    out.disparities = {window ? DisparityRegression(g.prob0, window) : g.disp0,
                       window ? DisparityRegression(g.prob1, window) : g.disp1};
  }
  out.cost = g.cost;
  if (reassembly_ == nullptr) {
    out.probability = g.distribution;
    out.disparity = g.disp2;
  } else {
    out.offset = sampling.offset;
    out.modulation = sampling.modulation;
    out.probability = Softmax(CostReassemble(Neg(g.cost), sampling.offset, sampling.modulation), 1);
    out.disparity = DisparityRegression(out.probability, window);
    out.macs.emplace_back("CSR (U-Net + offset convs)", csr_macs);
  }
  out.probabilities.push_back(out.probability);
  out.disparities.push_back(out.disparity);
  return out;
}

LacGanetLoss LacGanet::Loss(const LacGanetOutput& out, const Tensor& gt, double mu, double laplace_scale) const {
  if (out.disparities.size() != 3) {
    throw InvalidArgument("LacGanet::Loss: needs the three outputs of a training-mode Run, got " +
                          std::to_string(out.disparities.size()));
  }
  if (!gt.defined() || gt.shape() != out.disparity.shape()) {
    throw InvalidArgument("LacGanet::Loss: ground truth " + (gt.defined() ? ShapeString(gt.shape()) : "undefined") +
                          " must match the disparity " + ShapeString(out.disparity.shape()));
  }
  std::vector<double> m = gt.ToDoubleVector(), t = m;
  for (size_t i = 0; i < m.size(); ++i) {
    const bool valid = std::isfinite(t[i]) && t[i] >= 0.0 && t[i] < options_.max_disparity;
    m[i] = valid ? 1.0 : 0.0;
    t[i] = valid ? t[i] : 0.0;  // NaN must not reach the loss even where masked
  }
  const DType dt = out.disparity.dtype();
  const Tensor mask = Tensor::FromVector(m, gt.shape()).To(dt), target = Tensor::FromVector(t, gt.shape()).To(dt);
  LacGanetLoss loss;
  Tensor sl1, ce;
  auto add = [](const Tensor& acc, const Tensor& term, double w) {
    const Tensor x = MulScalar(term, w);
    return acc.defined() ? Add(acc, x) : x;
  };
  for (int k = 0; k < 3; ++k) {
    loss.smooth_l1.push_back(MaskedSmoothL1(out.disparities[k], target, mask));
    sl1 = add(sl1, loss.smooth_l1.back(), kGanetLossWeights[k]);
    // The LGA head's distribution is signed: its log is NaN, so it has no cross-entropy term.
    const bool valid_distribution = k < 2 || options_.refine == RefineMode::kCsr;
    if (options_.unimodal && valid_distribution) {
      loss.cross_entropy.push_back(
          LaplacianCrossEntropy(Log(AddScalar(out.probabilities[k], 1e-8)), target, mask, laplace_scale));
      ce = add(ce, loss.cross_entropy.back(), kGanetLossWeights[k]);
    }
  }
  loss.total = options_.unimodal ? Add(MulScalar(sl1, mu), ce) : sl1;
  return loss;
}

}  // namespace stereo::nn::models
