#include "stereo/nn/stages/learned_cost_stage.h"

#include <algorithm>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/census/census_costs.h"
#include "stereo/lsp/lsp_block.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/frame_bridge.h"

namespace stereo::nn {

OptionsSchema<LearnedCostOptions> LearnedCostOptions::Schema() {
  using O = LearnedCostOptions;
  return OptionsSchema<O>()
      .Int("layers", &O::layers, "3x3 conv layers, 2..8 (must match the weights)")
      .Int("channels", &O::channels, "feature channels per layer, 4..256 (must match the weights)")
      .String("dilations", &O::dilations, "LSP dilations on the features, e.g. \"1,2\" (quote commas), or none")
      .Float("lsp_weight", &O::lsp_weight, "weight of the LSP part of the descriptor, >= 0")
      .Float("census_weight", &O::census_weight, "weight of Hamming / bits of a Census mixed into the cost (0: none)")
      .Min(0)
      .Max(100)
      .Int("census_w", &O::census_w, "Census window width (odd)")
      .Min(1)
      .Max(9)
      .Odd()
      .Int("census_h", &O::census_h, "Census window height (odd)")
      .Min(1)
      .Max(9)
      .Odd()
      .String("weights", &O::weights, "safetensors weights (empty: the embedded default; --weights fills it)");
}

models::LearnedCostNetOptions LearnedCostOptions::ToModelOptions() const {
  models::LearnedCostNetOptions o;
  o.layers = layers;
  o.channels = channels;
  o.dilations = dilations == "none" ? std::vector<int>{} : lsp::ParseDilations(dilations);
  o.lsp_weight = lsp_weight;
  return o;
}

bool LearnedCostOptions::IsValid(std::string* error) const {
  if (!Schema().Check(*this, error)) return false;
  if (census_weight > 0 && census_w == 1 && census_h == 1) {
    if (error != nullptr) *error = "census_w, census_h: a 1x1 Census window compares no neighbours (use e.g. 9x7)";
    return false;
  }
  try {
    return ToModelOptions().IsValid(error);
  } catch (const InvalidArgument& e) {
    if (error != nullptr) *error = e.what();
    return false;
  }
}

LearnedDescriptors ComputeLearnedDescriptors(models::LearnedCostNet& net, const Image& image) {
  NoGradGuard no_grad;
  const Tensor d = net.Forward(ImageToNetworkInput(image));  // 1 x C x H x W
  LearnedDescriptors out;
  out.channels = static_cast<int>(d.size(1));
  out.height = static_cast<int>(d.size(2));
  out.width = static_cast<int>(d.size(3));
  const size_t plane = static_cast<size_t>(out.width) * out.height;
  out.values.resize(plane * out.channels);
  const float* src = d.data<float>();
  ParallelFor(0, out.height, 8, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < out.width; ++x) {
        const size_t p = static_cast<size_t>(y) * out.width + x;
        float* dst = &out.values[p * out.channels];
        for (int c = 0; c < out.channels; ++c) dst[c] = src[c * plane + p];
      }
  });
  return out;
}

void LearnedCostVolume(const Context& context, const LearnedDescriptors& left, const LearnedDescriptors& right,
                       int min_disparity, int num_disparities, CostVolume* cost) {
  if (left.width != right.width || left.height != right.height || left.channels != right.channels ||
      left.values.size() != static_cast<size_t>(left.width) * left.height * left.channels ||
      right.values.size() != left.values.size()) {
    throw InvalidArgument("learned_cost: left and right descriptors differ in size (" + std::to_string(left.width) +
                          "x" + std::to_string(left.height) + "x" + std::to_string(left.channels) + " vs " +
                          std::to_string(right.width) + "x" + std::to_string(right.height) + "x" +
                          std::to_string(right.channels) + ")");
  }
  if (num_disparities < 1) {
    throw InvalidArgument("learned_cost: empty disparity range (" + std::to_string(num_disparities) + " disparities)");
  }
  const int width = left.width, height = left.height, channels = left.channels;
  CheckMemoryBudget(context, static_cast<size_t>(width) * height * num_disparities * sizeof(float),
                    "learned_cost volume " + std::to_string(width) + "x" + std::to_string(height) + "x" +
                        std::to_string(num_disparities) + " float32");
  cost->Reset(width, height, min_disparity, num_disparities, CostType::kF32, Polarity::kCost);
  cost->set_cost_bound(2.0);
  const float worst = static_cast<float>(cost->WorstValue());
  ParallelFor(0, height, 4, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* lrow = &left.values[static_cast<size_t>(y) * width * channels];
      const float* rrow = &right.values[static_cast<size_t>(y) * width * channels];
      for (int x = 0; x < width; ++x) {
        float* out = cost->pixel<float>(y, x);
        const float* a = lrow + static_cast<size_t>(x) * channels;
        for (int k = 0; k < num_disparities; ++k) {
          const int xr = x - min_disparity - k;
          if (xr < 0 || xr >= width) {
            out[k] = worst;
            continue;
          }
          const float* b = rrow + static_cast<size_t>(xr) * channels;
          float dot = 0.0f;
          for (int c = 0; c < channels; ++c) dot += a[c] * b[c];
          out[k] = 1.0f - dot;
        }
      }
    }
  });
}

void AddCensusToLearnedCost(const Context& context, const Image& left, const Image& right, float weight,
                            int census_w, int census_h, CostVolume* cost) {
  if (left.width() < census_w || left.height() < census_h) {
    throw InvalidArgument("learned_cost: image of " + std::to_string(left.width()) + "x" +
                          std::to_string(left.height()) + " is smaller than the " + std::to_string(census_w) + "x" +
                          std::to_string(census_h) + " Census window");
  }
  census::CensusDescriptors lc, rc;
  census::CensusTransform(context, left.Gray(), census_w, census_h, &lc);
  census::CensusTransform(context, right.Gray(), census_w, census_h, &rc);
  CostVolume hamming;
  census::HammingCostVolume(context, lc, rc, cost->min_disparity(), cost->num_disparities(), &hamming);
  const float worst = static_cast<float>(cost->WorstValue());
  const float scale = weight / static_cast<float>(lc.num_bits);
  const size_t per_row = cost->num_elements() / cost->height();
  float* c = cost->data<float>();
  const uint8_t* h = hamming.data<uint8_t>();
  ParallelFor(0, cost->height(), 8, [&](int y0, int y1) {
    for (size_t i = y0 * per_row; i < y1 * per_row; ++i) {
      if (c[i] != worst) c[i] += scale * static_cast<float>(h[i]);
    }
  });
  cost->set_cost_bound(cost->cost_bound() + weight);
}

std::unique_ptr<models::LearnedCostNet> LoadLearnedCostNet(const LearnedCostOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("learned_cost: " + error);
  SafetensorsContent content;
  std::string source = options.weights;
  if (options.weights.empty()) {
    source = "<embedded>";
    if (EmbeddedLearnedCostWeights().empty()) {
      throw InvalidArgument("learned_cost: this build has no embedded weights; pass weights=FILE or --weights FILE");
    }
    content = ParseSafetensors(EmbeddedLearnedCostWeights(), source);
  } else {
    content = ReadSafetensors(options.weights);
  }
  Rng rng(0);
  auto net = std::make_unique<models::LearnedCostNet>(options.ToModelOptions(), &rng);
  LoadStateDictReport report;
  try {
    report = net->LoadStateDict(content.tensors);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument("learned_cost: weights '" + source + "' do not fit layers=" +
                          std::to_string(options.layers) + ", channels=" + std::to_string(options.channels) + ": " +
                          e.what());
  }
  if (!report.ok()) throw InvalidArgument("learned_cost: weights '" + source + "' do not fit: " + report.ToString());
  net->Eval();
  return net;
}

models::LearnedCostNet& LearnedCostStage::Network() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (network_ == nullptr) network_ = LoadLearnedCostNet(options_);
  return *network_;
}

void LearnedCostStage::Run(const Context& context, StereoFrame* frame) const {
  const Image& left = frame->left;
  const Image& right = frame->right;
  if (left.width() != right.width() || left.height() != right.height()) {
    throw InvalidArgument("learned_cost: left and right images differ in size (" + std::to_string(left.width()) + "x" +
                          std::to_string(left.height()) + " vs " + std::to_string(right.width()) + "x" +
                          std::to_string(right.height()) + ")");
  }
  const size_t pixels = static_cast<size_t>(left.width()) * left.height();
  // Peak: a few channels x H x W activations of the network on top of the volume.
  CheckMemoryBudget(context, pixels * sizeof(float) * (4 * static_cast<size_t>(options_.channels) +
                                                       static_cast<size_t>(frame->num_disparities())),
                    "learned_cost activations and volume at " + std::to_string(left.width()) + "x" +
                        std::to_string(left.height()));
  models::LearnedCostNet& net = Network();
  LearnedDescriptors dl, dr;
  {
    std::lock_guard<std::mutex> lock(mutex_);  // one inference at a time per stage
    dl = ComputeLearnedDescriptors(net, left);
    if (context.progress) context.progress(0.4);
    dr = ComputeLearnedDescriptors(net, right);
  }
  if (context.progress) context.progress(0.8);
  LearnedCostVolume(context, dl, dr, frame->min_disparity, frame->num_disparities(), &frame->cost);
  if (options_.census_weight > 0) {
    AddCensusToLearnedCost(context, left, right, options_.census_weight, options_.census_w, options_.census_h,
                           &frame->cost);
  }
  if (context.progress) context.progress(1.0);
}

}  // namespace stereo::nn
