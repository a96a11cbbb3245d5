#include "stereo/nn/models/gwcnet_features.h"

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {
namespace {

// PSMNet BasicBlock: conv1 = (convbn, ReLU), conv2 = convbn, + (downsampled) input, no ReLU.
class BasicBlock : public Module {
 public:
  BasicBlock(int inplanes, int planes, int stride, bool downsample, int dilation, Rng* rng) {
    auto c1 = std::make_shared<Sequential>();
    c1->Add(ConvBn2d(inplanes, planes, 3, stride, 1, dilation, rng));
    c1->Add(MakeRelu());
    conv1_ = RegisterModule("conv1", c1);
    conv2_ = RegisterModule("conv2", ConvBn2d(planes, planes, 3, 1, 1, dilation, rng));
    if (downsample) {
      auto ds = std::make_shared<Sequential>();
      ds->Add(MakeConv2d(inplanes, planes, 1, stride, 0, false, rng));
      BatchNormOptions bn;
      bn.num_features = planes;
      ds->Add(std::make_shared<layers::BatchNorm2d>(bn));
      downsample_ = RegisterModule("downsample", ds);
    }
  }
  Tensor Forward(const Tensor& x) override {
    Tensor out = conv2_->Forward(conv1_->Forward(x));
    return Add(out, downsample_ ? downsample_->Forward(x) : x);
  }

 private:
  std::shared_ptr<Module> conv1_, conv2_, downsample_;
};

}  // namespace

const char* LspModeName(LspMode mode) {
  switch (mode) {
    case LspMode::kNone: return "none";
    case LspMode::kSingle: return "ss";
    case LspMode::kFused: return "sl";
    case LspMode::kFull: return "full";
  }
  return "?";
}

bool FeatureOptions::IsValid(std::string* error) const {
  if (lsp == LspMode::kNone) return true;
  return lsp_options.IsValid(error);
}

int FeatureOptions::lsp_channels() const {
  switch (lsp) {
    case LspMode::kNone: return 0;
    case LspMode::kSingle: return 3 * lsp_options.channels;
    case LspMode::kFused: return lsp_options.output_channels();
    case LspMode::kFull: return 3 * lsp_options.output_channels();
  }
  return 0;
}

std::shared_ptr<Sequential> FeatureExtraction::MakeLayer(int planes, int blocks, int stride, int dilation, Rng* rng) {
  auto seq = std::make_shared<Sequential>();
  const bool downsample = stride != 1 || inplanes_ != planes;
  seq->Add(std::make_shared<BasicBlock>(inplanes_, planes, stride, downsample, dilation, rng));
  inplanes_ = planes;
  for (int i = 1; i < blocks; ++i) seq->Add(std::make_shared<BasicBlock>(planes, planes, 1, false, dilation, rng));
  return seq;
}

FeatureExtraction::FeatureExtraction(const FeatureOptions& options, Rng* rng) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("FeatureExtraction: " + error);
  if (options_.lsp == LspMode::kSingle) options_.lsp_options.dilations = {1};
  auto first = std::make_shared<Sequential>();
  first->Add(ConvBn2d(3, 32, 3, 2, 1, 1, rng));
  first->Add(MakeRelu());
  first->Add(ConvBn2d(32, 32, 3, 1, 1, 1, rng));
  first->Add(MakeRelu());
  first->Add(ConvBn2d(32, 32, 3, 1, 1, 1, rng));
  first->Add(MakeRelu());
  firstconv_ = RegisterModule("firstconv", first);
  layer1_ = RegisterModule("layer1", MakeLayer(32, 3, 1, 1, rng));
  layer2_ = RegisterModule("layer2", MakeLayer(64, 16, 2, 1, rng));
  layer3_ = RegisterModule("layer3", MakeLayer(128, 3, 1, 1, rng));
  layer4_ = RegisterModule("layer4", MakeLayer(128, 3, 1, 2, rng));
  auto last = std::make_shared<Sequential>();
  last->Add(ConvBn2d(320 + options_.lsp_channels(), 128, 3, 1, 1, 1, rng));
  last->Add(MakeRelu());
  last->Add(MakeConv2d(128, 32, 1, 1, 0, false, rng));
  lastconv_ = RegisterModule("lastconv", last);
  if (options_.lsp == LspMode::kFused) {
    embeddings_.push_back(RegisterModule("embedding", lsp::MakeLspEmbedding(320, 128, 128, rng)));
    structure_.push_back(RegisterModule("to_sf", std::make_shared<lsp::StructureFeature>(options_.lsp_options, rng)));
  } else if (options_.lsp != LspMode::kNone) {
    const int in[3] = {64, 128, 128};
    for (int level = 0; level < 3; ++level) {
      const std::string suffix = "_l" + std::to_string(level + 2);
      embeddings_.push_back(RegisterModule("embedding" + suffix, lsp::MakeLspEmbedding(in[level], 64, 64, rng)));
      structure_.push_back(
          RegisterModule("to_sf" + suffix, std::make_shared<lsp::StructureFeature>(options_.lsp_options, rng)));
    }
  }
}

FeatureOutput FeatureExtraction::Extract(const Tensor& image) {
  Tensor l2 = layer2_->Forward(layer1_->Forward(firstconv_->Forward(image)));
  Tensor l3 = layer3_->Forward(l2);
  Tensor l4 = layer4_->Forward(l3);
  FeatureOutput out;
  std::vector<Tensor> parts{l2, l3, l4};
  if (options_.lsp == LspMode::kFused) {
    Tensor cf = Concat(parts, 1);
    out.lsp_parts.push_back(structure_[0]->Forward(embeddings_[0]->Forward(cf)));
    out.feature = lastconv_->Forward(Concat({cf, out.lsp_parts[0]}, 1));
    return out;
  }
  if (options_.lsp != LspMode::kNone) {
    // The LSP branch reads detached features: it sends no gradient into the backbone.
    for (int level = 0; level < 3; ++level) {
      out.lsp_parts.push_back(structure_[level]->Forward(embeddings_[level]->Forward(parts[level].Detach())));
    }
    parts.insert(parts.end(), out.lsp_parts.begin(), out.lsp_parts.end());
  }
  Tensor cat = Concat(parts, 1);
  parts.clear();
  l2 = l3 = l4 = Tensor();
  out.feature = lastconv_->Forward(cat);
  return out;
}

}  // namespace stereo::nn::models
