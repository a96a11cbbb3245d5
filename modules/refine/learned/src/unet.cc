#include "stereo/refine/learned/unet.h"

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::refine {
namespace {

// Holds its layers in a child Sequential named "conv" (official conv_block / up_conv keys:
// Conv1.conv.0.weight, Up5.up.1.weight).
class Wrapped : public nn::Module {
 public:
  Wrapped(const char* name, std::shared_ptr<nn::Sequential> seq) : seq_(RegisterModule(name, std::move(seq))) {}
  nn::Tensor Forward(const nn::Tensor& x) override { return seq_->Forward(x); }

 private:
  std::shared_ptr<nn::Sequential> seq_;
};

std::shared_ptr<nn::Module> ConvBlock(int in, int out, nn::Rng* rng) {
  auto seq = std::make_shared<nn::Sequential>();
  for (int i = 0; i < 2; ++i) {
    seq->Add(nn::MakeConv2d(i == 0 ? in : out, out, 3, 1, 1, false, rng));
    nn::BatchNormOptions bn;
    bn.num_features = out;
    seq->Add(std::make_shared<nn::layers::BatchNorm2d>(bn));
    seq->Add(nn::MakeRelu());
  }
  return std::make_shared<Wrapped>("conv", seq);
}

std::shared_ptr<nn::Module> UpConv(int in, int out, nn::Rng* rng) {
  auto seq = std::make_shared<nn::Sequential>();
  seq->Add(std::make_shared<nn::Lambda>([](const nn::Tensor& x) { return nn::UpsampleNearest2x(x); }));
  seq->Add(nn::MakeConv2d(in, out, 3, 1, 1, true, rng));
  nn::BatchNormOptions bn;
  bn.num_features = out;
  seq->Add(std::make_shared<nn::layers::BatchNorm2d>(bn));
  seq->Add(nn::MakeRelu());
  return std::make_shared<Wrapped>("up", seq);
}

}  // namespace

UNet::UNet(int in_channels, int out_channels, nn::Rng* rng, int base_channels) {
  if (base_channels < 1) throw InvalidArgument("UNet: base_channels must be >= 1, got " + std::to_string(base_channels));
  const int b1 = base_channels, b2 = 2 * base_channels, b4 = 4 * base_channels;
  conv1_ = RegisterModule("Conv1", ConvBlock(in_channels, b1, rng));
  conv2_ = RegisterModule("Conv2", ConvBlock(b1, b2, rng));
  conv3_ = RegisterModule("Conv3", ConvBlock(b2, b4, rng));
  conv4_ = RegisterModule("Conv4", ConvBlock(b4, b4, rng));
  conv5_ = RegisterModule("Conv5", ConvBlock(b4, b4, rng));
  up5_ = RegisterModule("Up5", UpConv(b4, b4, rng));
  up_conv5_ = RegisterModule("Up_conv5", ConvBlock(2 * b4, b4, rng));
  up4_ = RegisterModule("Up4", UpConv(b4, b4, rng));
  up_conv4_ = RegisterModule("Up_conv4", ConvBlock(2 * b4, b4, rng));
  up3_ = RegisterModule("Up3", UpConv(b4, b2, rng));
  up_conv3_ = RegisterModule("Up_conv3", ConvBlock(2 * b2, b2, rng));
  up2_ = RegisterModule("Up2", UpConv(b2, b1, rng));
  up_conv2_ = RegisterModule("Up_conv2", ConvBlock(2 * b1, b1, rng));
  conv_1x1_ = RegisterModule("Conv_1x1", nn::MakeConv2d(b1, out_channels, 1, 1, 0, true, rng));
}

nn::Tensor UNet::Forward(const nn::Tensor& x) {
  if (x.dim() != 4 || x.size(2) % 16 != 0 || x.size(3) % 16 != 0) {
    throw InvalidArgument("UNet: input " + nn::ShapeString(x.shape()) + " must be N x C x H x W with H, W multiples of 16");
  }
  nn::Tensor x1 = conv1_->Forward(x);
  nn::Tensor x2 = conv2_->Forward(nn::MaxPool2d(x1, 2, 2));
  nn::Tensor x3 = conv3_->Forward(nn::MaxPool2d(x2, 2, 2));
  nn::Tensor x4 = conv4_->Forward(nn::MaxPool2d(x3, 2, 2));
  nn::Tensor d = conv5_->Forward(nn::MaxPool2d(x4, 2, 2));
  d = up_conv5_->Forward(nn::Concat({x4, up5_->Forward(d)}, 1));
  x4 = nn::Tensor();
  d = up_conv4_->Forward(nn::Concat({x3, up4_->Forward(d)}, 1));
  x3 = nn::Tensor();
  d = up_conv3_->Forward(nn::Concat({x2, up3_->Forward(d)}, 1));
  x2 = nn::Tensor();
  d = up_conv2_->Forward(nn::Concat({x1, up2_->Forward(d)}, 1));
  return nn::Relu(conv_1x1_->Forward(d));
}

}  // namespace stereo::refine
