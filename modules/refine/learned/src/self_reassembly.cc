#include "stereo/refine/learned/self_reassembly.h"

#include "stereo/base/error.h"
#include "stereo/core/options.h"
#include "stereo/nn/ops.h"

namespace stereo::refine {
namespace {
// Holds p_conv and m_conv under the official "offset_conv" prefix.
class OffsetConv : public nn::Module {
 public:
  OffsetConv(int in, int nodes, nn::Rng* rng) {
    p_conv = RegisterModule("p_conv", nn::MakeConv2d(in, 2 * nodes, 1, 1, 0, true, rng));
    m_conv = RegisterModule("m_conv", nn::MakeConv2d(in, nodes, 1, 1, 0, true, rng));
  }
  std::shared_ptr<nn::layers::Conv2d> p_conv, m_conv;
};

// conv(x) with the gradients of x, weight and bias scaled (the official legacy backward hook).
nn::Tensor ScaledConv(const nn::layers::Conv2d& conv, const nn::Tensor& x, double scale) {
  return nn::Conv2d(nn::ScaleGradient(x, scale), nn::ScaleGradient(conv.weight(), scale),
                    nn::ScaleGradient(conv.bias(), scale));
}
}  // namespace

bool SelfReassemblyOptions::IsValid(std::string* error) const {
  std::string e;
  if (nodes < 1 || nodes > 16) e = "nodes must be in 1..16 (got " + std::to_string(nodes) + ")";
  else if (feature_channels < 1) e = "feature_channels must be >= 1";
  else if (unet_channels < 1 || unet_channels > 64) e = "unet_channels must be in 1..64 (got " + std::to_string(unet_channels) + ")";
  else if (!(grad_scale >= 0.0)) e = "grad_scale must be >= 0";
  if (!e.empty() && error != nullptr) *error = e;
  return e.empty();
}

SelfReassembly::SelfReassembly(const SelfReassemblyOptions& options, nn::Rng* rng) : options_(options) {
  ThrowIfInvalid(options, "SelfReassembly");
  feature_net_ = RegisterModule("feature_net", std::make_shared<UNet>(3, options.feature_channels, rng, options.unet_channels));
  auto offset_conv = std::make_shared<OffsetConv>(options.feature_channels, options.nodes, rng);
  p_conv_ = offset_conv->p_conv;
  m_conv_ = offset_conv->m_conv;
  offset_conv_ = RegisterModule("offset_conv", offset_conv);
}

Reassembled SelfReassembly::Predict(const nn::Tensor& image) {
  nn::Tensor feature = feature_net_->Forward(image);
  Reassembled r;
  r.offset = ScaledConv(*p_conv_, feature, options_.grad_scale);
  r.modulation = nn::Sigmoid(ScaledConv(*m_conv_, feature, options_.grad_scale));
  return r;
}

Reassembled SelfReassembly::Forward(const nn::Tensor& image, const nn::Tensor& value) {
  if (value.dim() != 4 || image.dim() != 4 || value.size(0) != image.size(0) || value.size(2) != image.size(2) ||
      value.size(3) != image.size(3)) {
    throw InvalidArgument("SelfReassembly: value " + nn::ShapeString(value.shape()) + " and image " +
                          nn::ShapeString(image.shape()) + " must be N x C x H x W of the same N, H, W");
  }
  Reassembled r = Predict(image);
  r.value = nn::CostReassemble(value, r.offset, r.modulation);
  return r;
}

}  // namespace stereo::refine
