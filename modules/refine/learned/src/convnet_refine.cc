#include "stereo/refine/learned/convnet_refine.h"

#include <vector>

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::refine {
namespace {

constexpr double kSlope = 0.2;

std::shared_ptr<nn::Sequential> ConvBnLeaky(int in, int out, int dilation, nn::Rng* rng) {
  auto seq = std::make_shared<nn::Sequential>();
  seq->Add(nn::MakeConv2d(in, out, 3, 1, dilation, false, rng, dilation));
  nn::BatchNormOptions bn;
  bn.num_features = out;
  seq->Add(std::make_shared<nn::layers::BatchNorm2d>(bn));
  seq->Add(std::make_shared<nn::layers::LeakyReLU>(kSlope));
  return seq;
}

class DilatedBlock : public nn::Module {
 public:
  DilatedBlock(int channels, int dilation, nn::Rng* rng) {
    nn::BatchNormOptions bn;
    bn.num_features = channels;
    conv1_ = RegisterModule("conv1", nn::MakeConv2d(channels, channels, 3, 1, dilation, false, rng, dilation));
    bn1_ = RegisterModule("bn1", std::make_shared<nn::layers::BatchNorm2d>(bn));
    conv2_ = RegisterModule("conv2", nn::MakeConv2d(channels, channels, 3, 1, dilation, false, rng, dilation));
    bn2_ = RegisterModule("bn2", std::make_shared<nn::layers::BatchNorm2d>(bn));
  }
  nn::Tensor Forward(const nn::Tensor& x) override {
    nn::Tensor out = nn::LeakyRelu(bn1_->Forward(conv1_->Forward(x)), kSlope);
    out = bn2_->Forward(conv2_->Forward(out));
    return nn::LeakyRelu(nn::Add(out, x), kSlope);
  }

 private:
  std::shared_ptr<nn::Module> conv1_, bn1_, conv2_, bn2_;
};

}  // namespace

nn::Tensor WarpRightToLeft(const nn::Tensor& right, const nn::Tensor& disparity) {
  if (right.dim() != 4 || disparity.dim() != 4 || disparity.size(1) != 1 || disparity.size(0) != right.size(0) ||
      disparity.size(2) != right.size(2) || disparity.size(3) != right.size(3)) {
    throw InvalidArgument("WarpRightToLeft: right " + nn::ShapeString(right.shape()) + ", disparity " +
                          nn::ShapeString(disparity.shape()) + " (expected N x C x H x W and N x 1 x H x W)");
  }
  const int64_t n = right.size(0), h = right.size(2), w = right.size(3);
  std::vector<double> base_x(static_cast<size_t>(h * w)), base_y(static_cast<size_t>(h * w));
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) {
      base_x[y * w + x] = 2.0 * (w > 1 ? static_cast<double>(x) / (w - 1) : 0.0) - 1.0;
      base_y[y * w + x] = 2.0 * (h > 1 ? static_cast<double>(y) / (h - 1) : 0.0) - 1.0;
    }
  }
  const nn::Tensor bx = nn::Tensor::FromVector(base_x, {1, h, w, 1}).To(right.dtype());
  const nn::Tensor by = nn::Tensor::FromVector(base_y, {1, h, w, 1}).To(right.dtype());
  // grid x = 2 * (x / (W - 1) - d / W) - 1.
  nn::Tensor gx = nn::Add(nn::MulScalar(disparity.Reshape({n, h, w, 1}), -2.0 / static_cast<double>(w)), bx);
  nn::Tensor gy = by.Expand({n, h, w, 1});
  return nn::GridSample(right, nn::Concat({gx, gy}, 3), false);
}

ConvNetRefinement::ConvNetRefinement(nn::Rng* rng) {
  conv1_ = RegisterModule("conv1", ConvBnLeaky(6, 16, 1, rng));
  conv2_ = RegisterModule("conv2", ConvBnLeaky(1, 16, 1, rng));
  blocks_ = RegisterModule("dilated_blocks", std::make_shared<nn::Sequential>());
  for (int d : {1, 2, 4, 8, 1, 1}) blocks_->Add(std::make_shared<DilatedBlock>(32, d, rng));
  final_conv_ = RegisterModule("final_conv", nn::MakeConv2d(32, 1, 3, 1, 1, true, rng));
}

nn::Tensor ConvNetRefinement::Forward(const nn::Tensor& left, const nn::Tensor& right, const nn::Tensor& disparity) {
  nn::Tensor error = nn::Sub(WarpRightToLeft(right, disparity), left);
  nn::Tensor image_code = conv1_->Forward(nn::Concat({error, left}, 1));
  nn::Tensor features = nn::Concat({image_code, conv2_->Forward(disparity)}, 1);
  nn::Tensor residual = final_conv_->Forward(blocks_->Forward(features));
  return nn::Relu(nn::Add(disparity, residual));
}

}  // namespace stereo::refine
