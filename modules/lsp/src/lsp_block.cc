#include "stereo/lsp/lsp_block.h"

#include <sstream>

#include "stereo/base/error.h"
#include "stereo/core/options.h"
#include "stereo/nn/ops.h"

namespace stereo::lsp {

bool LspOptions::IsValid(std::string* error) const {
  std::string e;
  if (kernel < 3 || kernel % 2 == 0) e = "kernel must be odd and >= 3 (got " + std::to_string(kernel) + ")";
  else if (dilations.empty()) e = "at least one dilation is needed";
  else if (channels < 1) e = "channels must be >= 1 (got " + std::to_string(channels) + ")";
  for (int d : dilations) {
    if (e.empty() && d < 1) e = "dilations must be >= 1 (got " + std::to_string(d) + ")";
  }
  if (!e.empty() && error != nullptr) *error = e;
  return e.empty();
}

nn::Tensor LocalSimilarityPattern(const nn::Tensor& x, int kernel, int dilation) {
  return nn::Relu(nn::LspAffinity(x, kernel, dilation));
}

std::vector<int> ParseDilations(const std::string& text) {
  std::vector<int> out;
  std::string token;
  std::istringstream in(text);
  auto flush = [&]() {
    if (token.empty()) throw InvalidArgument("LSP dilations '" + text + "': empty entry (expected e.g. 1,2,4,8)");
    size_t used = 0;
    int value = 0;
    try {
      value = std::stoi(token, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != token.size() || value < 1 || value > 64) {
      throw InvalidArgument("LSP dilations '" + text + "': '" + token + "' is not an integer in 1..64");
    }
    out.push_back(value);
    token.clear();
  };
  for (char c : text) {
    if (c == ',' || c == ':' || c == '/') flush();
    else if (c != ' ') token += c;
  }
  flush();
  return out;
}

std::string FormatDilations(const std::vector<int>& dilations) {
  std::string s;
  for (int d : dilations) s += (s.empty() ? "" : ",") + std::to_string(d);
  return s;
}

StructureFeature::StructureFeature(const LspOptions& options, nn::Rng* rng) : options_(options) {
  ThrowIfInvalid(options, "StructureFeature");
  const int neighbours = options.kernel * options.kernel - 1;
  for (size_t i = 0; i < options.dilations.size(); ++i) {
    auto seq = std::make_shared<nn::Sequential>();
    seq->Add(nn::ConvBn2d(neighbours, options.channels, 1, 1, 0, 1, rng));
    seq->Add(nn::MakeRelu());
    convs_.push_back(RegisterModule("sfc_conv" + std::to_string(i + 1), seq));
  }
}

nn::Tensor StructureFeature::Forward(const nn::Tensor& x) {
  std::vector<nn::Tensor> parts;
  for (size_t i = 0; i < convs_.size(); ++i) {
    parts.push_back(convs_[i]->Forward(LocalSimilarityPattern(x, options_.kernel, options_.dilations[i])));
  }
  return parts.size() == 1 ? parts[0] : nn::Concat(parts, 1);
}

std::shared_ptr<nn::Sequential> MakeLspEmbedding(int in, int mid, int out, nn::Rng* rng) {
  auto seq = std::make_shared<nn::Sequential>();
  seq->Add(nn::ConvBn2d(in, mid, 3, 1, 1, 1, rng));
  seq->Add(nn::MakeRelu());
  seq->Add(nn::MakeConv2d(mid, out, 1, 1, 0, false, rng));
  return seq;
}

}  // namespace stereo::lsp
