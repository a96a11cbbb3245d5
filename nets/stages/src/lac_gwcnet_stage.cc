#include "stereo/nn/stages/lac_gwcnet_stage.h"

#include <algorithm>
#include <cstring>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/frame_bridge.h"

namespace stereo::nn {

OptionsSchema<LacGwcNetStageOptions> LacGwcNetStageOptions::Schema() {
  using O = LacGwcNetStageOptions;
  using models::LspMode;
  using models::RefineMode;
  return OptionsSchema<O>()
      .Choice("lsp", &O::lsp,
              {{"none", LspMode::kNone}, {"ss", LspMode::kSingle}, {"sl", LspMode::kFused}, {"full", LspMode::kFull}},
              "LSP setting: none, ss (dilation 1), sl (one fused embedding), full (layer2/3/4, the paper's F)")
      .Choice("refine", &O::refine,
              {{"none", RefineMode::kNone}, {"convnet", RefineMode::kConvNet}, {"dsr", RefineMode::kDsr},
               {"csr", RefineMode::kCsr}},
              "refinement: none, convnet (StereoDRNet-style), dsr (disparity) or csr (cost) self-reassembling")
      .Int("n", &O::nodes, "CSR / DSR neighbours per pixel N").Range(1, 16)
      .Bool("unimodal", &O::unimodal, "regress over argmax +-5 bins (true) or the full soft-argmin (false)")
      .Int("maxdisp", &O::max_disparity, "network disparity range [0, maxdisp), a multiple of 4").Range(4, 1024)
      .Int("lsp_window", &O::lsp_window, "LSP window size k").Min(3).Odd()
      .String("dilations", &O::dilations, "LSP dilations, e.g. \"1,2,4,8\" (quote commas in a text spec)")
      .Int("lsp_channels", &O::lsp_channels, "LSP maps per dilation").Min(1)
      .String("weights", &O::weights, "safetensors weights with the official key names (required; --weights fills it)")
      .Bool("cost", &O::cost, "also write the final disparity distribution to the cost volume");
}

models::LacGwcNetOptions LacGwcNetStageOptions::ToModelOptions() const {
  models::LacGwcNetOptions o;
  o.max_disparity = max_disparity;
  o.features.lsp = lsp;
  o.features.lsp_options.kernel = lsp_window;
  o.features.lsp_options.dilations = lsp::ParseDilations(dilations);
  o.features.lsp_options.channels = lsp_channels;
  o.refine = refine;
  o.nodes = nodes;
  o.unimodal = unimodal;
  return o;
}

bool LacGwcNetStageOptions::IsValid(std::string* error) const {
  if (!Schema().Check(*this, error)) return false;
  try {
    return ToModelOptions().IsValid(error);
  } catch (const InvalidArgument& e) {
    if (error != nullptr) *error = e.what();
    return false;
  }
}

void LoadLacWeights(const std::string& path, models::LacGwcNet* net) {
  SafetensorsContent content = ReadSafetensors(path);
  TensorMap state;
  int ignored = 0;
  for (auto& [key, t] : content.tensors) {
    const std::string bare = key.rfind("module.", 0) == 0 ? key.substr(7) : key;
    if (net->options().refine == models::RefineMode::kNone && bare.rfind("refine_module.", 0) == 0) {
      ++ignored;
      continue;
    }
    state[bare] = t;
  }
  const std::string config = std::string("lac_gwcnet(lsp=") + models::LspModeName(net->options().features.lsp) +
                             ",refine=" + models::RefineModeName(net->options().refine) + ")";
  LoadStateDictOptions options;
  options.strict = false;
  LoadStateDictReport report;
  try {
    report = net->LoadStateDict(state, options);  // throws on wrong shapes, listing every problem
  } catch (const InvalidArgument& e) {
    throw InvalidArgument("weights file '" + path + "' does not fit " + config + ": " + e.what());
  }
  if (!report.ok()) throw InvalidArgument("weights file '" + path + "' does not fit " + config + ": " + report.ToString());
  (void)ignored;
}

models::LacGwcNet& LacGwcNetStage::Network() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (network_ == nullptr) {
    if (options_.weights.empty()) {
      throw InvalidArgument(
          "stage 'lac_gwcnet' needs weights: pass --weights FILE or lac_gwcnet(weights=FILE) with a safetensors "
          "file (train one with `stereo train`, or convert an official checkpoint with "
          "tools/convert_torch_checkpoint.py)");
    }
    Rng rng(0);
    auto net = std::make_unique<models::LacGwcNet>(options_.ToModelOptions(), &rng);
    LoadLacWeights(options_.weights, net.get());
    net->Eval();
    net->set_keep_volumes(options_.cost);
    network_ = std::move(net);
  }
  return *network_;
}

size_t LacGwcNetStage::EstimatePeakBytes(int width, int height) const {
  const size_t h = static_cast<size_t>((height + 15) / 16 * 16), w = static_cast<size_t>((width + 15) / 16 * 16);
  const size_t d = static_cast<size_t>(options_.max_disparity);
  // Full-resolution D x H x W float volumes: two when they are kept (cost=true: logits and their
  // softmax, or the CSR output), else CSR's logits (the rest runs in slabs); plus the 3-D stack at
  // 1/4: the 64-channel volume and a few 32-channel activations.
  const size_t full_volumes = options_.cost ? 2 : (options_.refine == models::RefineMode::kCsr ? 1 : 0);
  const size_t full = full_volumes * d * h * w * sizeof(float);
  const size_t quarter = (64 + 3 * 32) * (d / 4) * (h / 4) * (w / 4) * sizeof(float);
  return full + quarter;
}

void LacGwcNetStage::Run(const Context& context, StereoFrame* frame) const {
  const int width = frame->left.width(), height = frame->left.height();
  CheckMemoryBudget(context, EstimatePeakBytes(width, height),
                    "lac_gwcnet activations at " + std::to_string(width) + "x" + std::to_string(height) +
                        ", maxdisp " + std::to_string(options_.max_disparity));
  models::LacGwcNet& net = Network();
  NoGradGuard no_grad;
  std::lock_guard<std::mutex> lock(mutex_);  // one inference at a time per stage
  // The estimate above refuses hopeless sizes before the weights load; this scope holds every
  // activation (and the padded inputs) to the same budget as they are allocated.
  MemoryBudgetOptions budget;
  budget.max_bytes = context.max_memory_bytes;
  budget.what = "lac_gwcnet activations at " + std::to_string(width) + "x" + std::to_string(height) +
                ", maxdisp " + std::to_string(options_.max_disparity);
  ScopedMemoryBudget scope(budget);
  models::PaddedPair padded =
      models::PadToMultipleOf16(ImageToNetworkInput(frame->left), ImageToNetworkInput(frame->right));
  if (context.progress) context.progress(0.05);
  models::LacGwcNetOutput out = net.Run(padded.left, padded.right);
  padded.left = padded.right = Tensor();
  frame->disparity.values = TensorToMat(padded.Crop(out.disparity));
  // Confidence: the probability mass of the +-5 window around the final distribution's peak
  // (the whole mass, 1, without the unimodal constraint), from the last distribution computed.
  // Without cost=true the network computed that mass a slab at a time (LacGwcNetOutput::confidence).
  const Tensor& prob = out.refined_probability.defined() ? out.refined_probability : out.probabilities.back();
  if (out.confidence.defined()) {
    frame->disparity.confidence = TensorToMat(padded.Crop(out.confidence));
  } else if (prob.defined()) {
    WriteDistribution(prob, 0, 0, options_.unimodal ? 5 : 0, options_.cost, frame);
  }
  if (context.keep_sampling && out.offset.defined()) WriteSampling(out.offset, out.modulation, frame);
  if (context.progress) context.progress(1.0);
}

}  // namespace stereo::nn
