#include "stereo/nn/models/learned_cost_net.h"

#include <cmath>

#include "stereo/base/error.h"
#include "stereo/lsp/lsp_block.h"
#include "stereo/nn/blocks.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {

bool LearnedCostNetOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (layers < 2 || layers > 8) return fail("layers must be in 2..8, got " + std::to_string(layers));
  if (channels < 4 || channels > 256) return fail("channels must be in 4..256, got " + std::to_string(channels));
  for (int r : dilations) {
    if (r < 1 || r > 16) return fail("LSP dilations must be in 1..16, got " + std::to_string(r));
  }
  if (!(lsp_weight >= 0.0)) return fail("lsp_weight must be >= 0, got " + std::to_string(lsp_weight));
  return true;
}

LearnedCostNet::LearnedCostNet(const LearnedCostNetOptions& options, Rng* rng) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("learned_cost network: " + error);
  for (int i = 0; i < options.layers; ++i) {
    const int in = i == 0 ? 3 : options.channels;
    convs_.push_back(RegisterModule("conv" + std::to_string(i), MakeConv2d(in, options.channels, 3, 1, 1, true, rng)));
  }
}

Tensor LearnedCostNet::Forward(const Tensor& image) {
  Tensor f = image;
  for (size_t i = 0; i < convs_.size(); ++i) {
    f = convs_[i]->Forward(f);
    if (i + 1 < convs_.size()) f = Relu(f);  // the last layer stays linear, as MC-CNN's
  }
  std::vector<Tensor> parts{L2NormalizeChannels(f)};
  if (!options_.dilations.empty()) {
    const double scale = options_.lsp_weight / std::sqrt(8.0 * static_cast<double>(options_.dilations.size()));
    for (int r : options_.dilations) parts.push_back(MulScalar(lsp::LocalSimilarityPattern(f, 3, r), scale));
  }
  return L2NormalizeChannels(parts.size() == 1 ? parts[0] : Concat(parts, 1));
}

Tensor CosineVolume(const Tensor& left, const Tensor& right, int num_disparities) {
  const Tensor mean = GroupCorrelationVolume(left, right, num_disparities, 1);  // N x 1 x D x H x W
  return MulScalar(Squeeze(mean, 1), static_cast<double>(left.size(1)));
}

}  // namespace stereo::nn::models
