#include "stereo/nn/stages/ganet_stage.h"

#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/frame_bridge.h"

namespace stereo::nn {

template <bool kLac>
GanetStageOptionsFor<kLac>::GanetStageOptionsFor() {
  if (!kLac) {
    lsp = models::LspMode::kNone;
    refine = models::RefineMode::kNone;
    unimodal = false;
  }
}

template <bool kLac>
OptionsSchema<GanetStageOptionsFor<kLac>> GanetStageOptionsFor<kLac>::Schema() {
  using O = GanetStageOptionsFor<kLac>;
  using models::LspMode;
  using models::RefineMode;
  // Explicit template arguments: the fields are the base's, and deduction would not convert them.
  return OptionsSchema<O>()
      .template Choice<LspMode>("lsp", &O::lsp, {{"none", LspMode::kNone}, {"full", LspMode::kFull}},
                                "LSP: none, or full (the feature net's three 1/3 levels) fused into the cost volume")
      .template Choice<RefineMode>("refine", &O::refine, {{"none", RefineMode::kNone}, {"csr", RefineMode::kCsr}},
                                   "final head: none (GA-Net's LGA) or csr (cost self-reassembling, no LGA)")
      .Int("n", &O::nodes, "CSR neighbours per pixel, 1..16")
      .Bool("unimodal", &O::unimodal, "regress over argmax +-5 bins and train with the cross-entropy (true)")
      .Int("maxdisp", &O::max_disparity, "network disparity range [0, maxdisp], a multiple of 12 in 12..384")
      .Int("lsp_window", &O::lsp_window, "LSP window size k (odd, >= 3)")
      .String("dilations", &O::dilations, "LSP dilations, e.g. \"1,2,4,8\" (quote commas in a text spec)")
      .Int("lsp_channels", &O::lsp_channels, "LSP maps per dilation, >= 1")
      .Int("lsp_fused", &O::lsp_fused, "LSP channels per view that enter the cost volume, 1..256")
      .template Choice<SgaBackward>("sga_backward", &O::sga_backward,
                                    {{"exact", SgaBackward::kExact}, {"official", SgaBackward::kOfficial}},
                                    "SGA gradient in training: exact, or the official kernel's (drops first-pixel terms)")
      .String("weights", &O::weights, "safetensors weights (required; --weights fills it)")
      .Bool("cost", &O::cost, "also write the final disparity distribution to the cost volume");
}

template struct GanetStageOptionsFor<false>;
template struct GanetStageOptionsFor<true>;

models::LacGanetOptions GanetStageOptions::ToModelOptions() const {
  models::LacGanetOptions o;
  o.max_disparity = max_disparity;
  o.lsp = lsp;
  o.lsp_options.kernel = lsp_window;
  o.lsp_options.dilations = lsp::ParseDilations(dilations);
  o.lsp_options.channels = lsp_channels;
  o.lsp_fused_channels = lsp_fused;
  o.refine = refine;
  o.nodes = nodes;
  o.unimodal = unimodal;
  o.sga_backward = sga_backward;
  return o;
}

bool GanetStageOptions::IsValid(std::string* error) const {
  try {
    return ToModelOptions().IsValid(error);
  } catch (const InvalidArgument& e) {
    if (error != nullptr) *error = e.what();
    return false;
  }
}

std::string CanonicalGanetSpec(const std::string& stage_name, const GanetStageOptions& options) {
  auto render = [&](auto typed) {
    static_cast<GanetStageOptions&>(typed) = options;
    return CanonicalSpec(stage_name, typed, {"weights", "cost"});
  };
  return stage_name == "lac_ganet" ? render(LacGanetStageOptions()) : render(GanetDeepStageOptions());
}

void LoadGanetWeights(const std::string& path, const std::string& stage_name, models::LacGanet* net) {
  SafetensorsContent content = ReadSafetensors(path);
  TensorMap state;
  for (auto& [key, t] : content.tensors) state[key.rfind("module.", 0) == 0 ? key.substr(7) : key] = t;
  LoadStateDictOptions options;
  options.strict = false;
  LoadStateDictReport report;
  const std::string what = "weights file '" + path + "' does not fit " + stage_name + "(lsp=" +
                           models::LspModeName(net->options().lsp) +
                           ",refine=" + models::RefineModeName(net->options().refine) + ")";
  try {
    report = net->LoadStateDict(state, options);  // throws on wrong shapes, listing every problem
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(what + ": " + e.what());
  }
  // The BN step counters are bookkeeping that some checkpoints (SyncBN) do not carry.
  std::vector<std::string> missing;
  for (const auto& key : report.missing) {
    if (key.size() < 19 || key.compare(key.size() - 19, 19, "num_batches_tracked") != 0) missing.push_back(key);
  }
  report.missing = missing;
  if (!report.ok()) throw InvalidArgument(what + ": " + report.ToString());
}

models::LacGanet& GanetStage::Network() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (network_ == nullptr) {
    if (options_.weights.empty()) {
      throw InvalidArgument("stage '" + name_ + "' needs weights: pass --weights FILE or " + name_ +
                            "(weights=FILE) with a safetensors file (train one with `stereo train`, or convert an "
                            "official GA-Net checkpoint with tools/convert_torch_checkpoint.py)");
    }
    auto net = std::make_unique<models::LacGanet>(options_.ToModelOptions());
    LoadGanetWeights(options_.weights, name_, net.get());
    net->Eval();
    network_ = std::move(net);
  }
  return *network_;
}

size_t GanetStage::EstimatePeakBytes(int width, int height) const {
  const size_t h = static_cast<size_t>((height + 47) / 48 * 48), w = static_cast<size_t>((width + 47) / 48 * 48);
  const size_t d3 = static_cast<size_t>(options_.max_disparity / 3 + 1), d = options_.max_disparity + 1;
  const size_t extra = options_.lsp == models::LspMode::kNone ? 0 : 2 * options_.lsp_fused;
  // The concatenation volume and four 32-channel 3-D activations at 1/3, plus three
  // full-resolution (maxdisp + 1) x H x W volumes (cost, its LGA / CSR copy, the distribution).
  const size_t third = (64 + extra + 4 * 32) * d3 * (h / 3) * (w / 3) * sizeof(float);
  return third + 3 * d * h * w * sizeof(float);
}

void GanetStage::Run(const Context& context, StereoFrame* frame) const {
  const int width = frame->left.width(), height = frame->left.height();
  CheckMemoryBudget(context, EstimatePeakBytes(width, height),
                    name_ + " activations at " + std::to_string(width) + "x" + std::to_string(height) + ", maxdisp " +
                        std::to_string(options_.max_disparity));
  models::LacGanet& net = Network();
  NoGradGuard no_grad;
  // Per-image normalisation is invariant to the per-channel affine map of ImageToNetworkInput.
  int64_t top = 0, left = 0;
  const Tensor l = models::GanetPadToMultiple(models::GanetNormalize(ImageToNetworkInput(frame->left)), 48, &top, &left);
  const Tensor r = models::GanetPadToMultiple(models::GanetNormalize(ImageToNetworkInput(frame->right)), 48,
                                              nullptr, nullptr);
  if (context.progress) context.progress(0.05);
  std::lock_guard<std::mutex> lock(mutex_);  // one inference at a time per stage
  const models::LacGanetOutput out = net.Run(l, r);
  frame->disparity.values = TensorToMat(out.disparity.Narrow(1, top, height).Narrow(2, left, width).Clone());
  WriteDistribution(out.probability, top, left, options_.unimodal ? 5 : 0, options_.cost, frame);
  if (context.progress) context.progress(1.0);
}

}  // namespace stereo::nn
