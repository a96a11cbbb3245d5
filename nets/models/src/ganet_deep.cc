// GA-Net-deep: the official module tree (names, shapes, order) and its forward pass.
// See ganet_deep.h; line references are to feihuzhang/GANet@0d9d94f models/GANet_deep.py.
#include "stereo/nn/models/ganet_deep.h"

#include <cmath>
#include <utility>

#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/layers.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {
namespace {

using K3 = std::array<int, 3>;  // (d, h, w); d is ignored for 2-D layers

// Fills a fresh tensor with N(0, std^2) or U(-bound, bound) (no autograd).
Tensor InitTensor(const Shape& shape, DType dtype, Rng* rng, bool normal, double scale) {
  Tensor t = Tensor::Empty(shape, dtype);
  const int64_t n = t.numel();
  for (int64_t i = 0; i < n; ++i) {
    const double v = normal ? scale * rng->Normal() : rng->Uniform(-scale, scale);
    if (dtype == DType::kF32) t.data<float>()[i] = static_cast<float>(v);
    else t.data<double>()[i] = v;
  }
  return t;
}

// A bias-free convolution or transposed convolution, 2-D or 3-D, with PyTorch's weight layout
// and the official initialisation (L382-387): kaiming_normal_(fan_out, relu) for convolutions,
// PyTorch's default U(+-1/sqrt(fan_in)) for transposed ones (not in the official isinstance list).
class ConvLayer : public Module {
 public:
  ConvLayer(int dims, bool deconv, int in, int out, K3 kernel, K3 stride, K3 padding, DType dtype, Rng* rng)
      : dims_(dims), deconv_(deconv), stride_(stride), padding_(padding) {
    Shape shape{deconv ? in : out, deconv ? out : in};
    int64_t taps = 1;
    for (int i = 3 - dims; i < 3; ++i) {
      shape.push_back(kernel[i]);
      taps *= kernel[i];
    }
    const double fan = static_cast<double>(out) * static_cast<double>(taps);
    weight_ = RegisterParameter("weight", deconv ? InitTensor(shape, dtype, rng, false, 1.0 / std::sqrt(fan))
                                                 : InitTensor(shape, dtype, rng, true, std::sqrt(2.0 / fan)));
  }

  Tensor Forward(const Tensor& x) override {
    if (dims_ == 2 && !deconv_) {
      Conv2dParams p;
      p.stride = {stride_[1], stride_[2]};
      p.padding = {padding_[1], padding_[2]};
      return Conv2d(x, weight_, {}, p);
    }
    if (dims_ == 3 && !deconv_) {
      Conv3dParams p;
      p.stride = stride_;
      p.padding = padding_;
      return Conv3d(x, weight_, {}, p);
    }
    ConvTranspose3dParams p;
    p.stride = stride_;
    p.padding = padding_;
    if (dims_ == 3) return ConvTranspose3d(x, weight_, {}, p);
    // A 2-D transposed convolution is the D = 1 case of the 3-D one.
    p.stride[0] = 1;
    p.padding[0] = 0;
    const Shape& ws = weight_.shape();
    const Tensor y = ConvTranspose3d(Unsqueeze(x, 2), weight_.Reshape({ws[0], ws[1], 1, ws[2], ws[3]}), {}, p);
    return Squeeze(y, 2);
  }

 private:
  int dims_;
  bool deconv_;
  K3 stride_, padding_;
  Tensor weight_;
};

// Affine batch norm with the official SyncBN's eval formula: the std is formed as
// sqrt((rv + rm^2) - rm^2 + eps) in the working precision (sync_bn_cuda.cu L273), which differs
// from sqrt(rv + eps) in float32 when rm^2 >> rv.
class GanetBatchNorm : public Module {
 public:
  GanetBatchNorm(int channels, int input_dims, DType dtype) : input_dims_(input_dims) {
    weight_ = RegisterParameter("weight", Tensor::Ones({channels}, dtype));
    bias_ = RegisterParameter("bias", Tensor::Zeros({channels}, dtype));
    running_mean_ = RegisterBuffer("running_mean", Tensor::Zeros({channels}, dtype));
    running_var_ = RegisterBuffer("running_var", Tensor::Ones({channels}, dtype));
    tracked_ = RegisterBuffer("num_batches_tracked", Tensor::Zeros({}, DType::kI64));
  }

  Tensor Forward(const Tensor& x) override {
    if (!x.defined() || x.dim() != input_dims_) {
      throw InvalidArgument(std::string(input_dims_ == 4 ? "BatchNorm2d" : "BatchNorm3d") + ": expected a " +
                            std::to_string(input_dims_) + "-D input, got " +
                            (x.defined() ? ShapeString(x.shape()) : std::string("undefined")));
    }
    if (training()) {
      tracked_.data<int64_t>()[0] += 1;
      return BatchNorm(x, weight_, bias_, running_mean_, running_var_, true, 0.1, 1e-5);
    }
    Tensor var = Tensor::Empty(running_var_.shape(), running_var_.dtype());
    const int64_t c = var.numel();
    if (var.dtype() == DType::kF32) {
      const float* m = running_mean_.data<float>();
      const float* v = running_var_.data<float>();
      for (int64_t i = 0; i < c; ++i) {
        const float m2 = m[i] * m[i];
        var.data<float>()[i] = (v[i] + m2) - m2;
      }
    } else {
      const double* m = running_mean_.data<double>();
      const double* v = running_var_.data<double>();
      for (int64_t i = 0; i < c; ++i) {
        const double m2 = m[i] * m[i];
        var.data<double>()[i] = (v[i] + m2) - m2;
      }
    }
    return BatchNorm(x, weight_, bias_, running_mean_, var, false, 0.1, 1e-5);
  }

 private:
  int input_dims_;
  Tensor weight_, bias_, running_mean_, running_var_, tracked_;
};

struct Ctx {
  DType dtype;
  Rng* rng;
};

// BasicConv (L15-41): conv (no bias) -> BN -> ReLU; always owns "conv" and "bn".
class BasicConv : public Module {
 public:
  BasicConv(const Ctx& ctx, int in, int out, bool deconv, bool is_3d, bool bn, bool relu, K3 kernel, K3 stride,
            K3 padding)
      : use_bn_(bn), relu_(relu) {
    const int dims = is_3d ? 3 : 2;
    conv_ = RegisterModule("conv", std::make_shared<ConvLayer>(dims, deconv, in, out, kernel, stride, padding,
                                                               ctx.dtype, ctx.rng));
    bn_ = RegisterModule("bn", std::make_shared<GanetBatchNorm>(out, dims + 2, ctx.dtype));
  }
  Tensor Forward(const Tensor& x) override {
    Tensor y = conv_->Forward(x);
    if (use_bn_) y = bn_->Forward(y);
    return relu_ ? Relu(y) : y;
  }

 private:
  bool use_bn_, relu_;
  std::shared_ptr<ConvLayer> conv_;
  std::shared_ptr<GanetBatchNorm> bn_;
};

K3 Cube(int k) { return {k, k, k}; }

// 2-D helpers: BasicConv(in, out, kernel_size=k, stride=s, padding=p).
std::shared_ptr<BasicConv> Conv2D(const Ctx& ctx, int in, int out, int k, int s, int p, bool relu = true) {
  return std::make_shared<BasicConv>(ctx, in, out, false, false, true, relu, Cube(k), Cube(s), Cube(p));
}
std::shared_ptr<BasicConv> Conv3D(const Ctx& ctx, int in, int out, int k, int s, int p, bool relu = true) {
  return std::make_shared<BasicConv>(ctx, in, out, false, true, true, relu, Cube(k), Cube(s), Cube(p));
}

// Conv2x (L44-71): conv1 (stride 2, or a transposed conv doubling the size), cat with rem, conv2.
class Conv2x : public Module {
 public:
  Conv2x(const Ctx& ctx, int in, int out, bool deconv, bool is_3d, bool relu = true) {
    const K3 kernel = deconv ? (is_3d ? K3{3, 4, 4} : K3{4, 4, 4}) : Cube(3);
    conv1_ = RegisterModule("conv1", std::make_shared<BasicConv>(ctx, in, out, deconv, is_3d, true, true, kernel,
                                                                  Cube(2), Cube(1)));
    conv2_ = RegisterModule("conv2", std::make_shared<BasicConv>(ctx, 2 * out, out, false, is_3d, true, relu, Cube(3),
                                                                  Cube(1), Cube(1)));
  }
  Tensor Forward(const Tensor& x, const Tensor& rem) {
    const Tensor y = conv1_->Forward(x);
    if (y.shape() != rem.shape()) {
      throw InvalidArgument("GANet Conv2x: upsampled " + ShapeString(y.shape()) + " does not match the skip input " +
                            ShapeString(rem.shape()) + " (input sizes must be multiples of 48)");
    }
    return conv2_->Forward(Concat({y, rem}, 1));
  }

 private:
  std::shared_ptr<BasicConv> conv1_, conv2_;
};

// Feature (L74-136): 2-D hourglass to 32 channels at 1/3; each output replaces the rem of its scale.
class Feature : public Module {
 public:
  explicit Feature(const Ctx& ctx) {
    auto start = RegisterModule("conv_start", std::make_shared<Sequential>());
    start->Add(Conv2D(ctx, 3, 32, 3, 1, 1));
    start->Add(Conv2D(ctx, 32, 32, 5, 3, 2));
    start->Add(Conv2D(ctx, 32, 32, 3, 1, 1));
    conv_start_ = start;
    const int ch[5] = {32, 48, 64, 96, 128};
    for (int i = 0; i < 4; ++i) {
      down_[i] = RegisterModule("conv" + std::to_string(i + 1) + "a", Conv2D(ctx, ch[i], ch[i + 1], 3, 2, 1));
    }
    for (int i = 3; i >= 0; --i) {
      deconv_a_[i] = RegisterModule("deconv" + std::to_string(i + 1) + "a",
                                    std::make_shared<Conv2x>(ctx, ch[i + 1], ch[i], true, false));
    }
    for (int i = 0; i < 4; ++i) {
      conv_b_[i] = RegisterModule("conv" + std::to_string(i + 1) + "b",
                                  std::make_shared<Conv2x>(ctx, ch[i], ch[i + 1], false, false));
    }
    for (int i = 3; i >= 0; --i) {
      deconv_b_[i] = RegisterModule("deconv" + std::to_string(i + 1) + "b",
                                    std::make_shared<Conv2x>(ctx, ch[i + 1], ch[i], true, false));
    }
  }

  Tensor Forward(const Tensor& image) override { return Extract(image, nullptr); }

  // The final feature; *levels (when given) also receives the 1/3-resolution maps of the way.
  Tensor Extract(const Tensor& image, GanetFeatureLevels* levels) {
    Tensor rem[5];
    Tensor x = conv_start_->Forward(image);
    rem[0] = x;
    if (levels != nullptr) (*levels)[0] = x;
    for (int i = 0; i < 4; ++i) rem[i + 1] = x = down_[i]->Forward(x);
    for (int i = 3; i >= 0; --i) rem[i] = x = deconv_a_[i]->Forward(x, rem[i]);
    if (levels != nullptr) (*levels)[1] = x;
    for (int i = 0; i < 4; ++i) {
      x = conv_b_[i]->Forward(x, rem[i + 1]);
      if (i < 3) rem[i + 1] = x;
    }
    for (int i = 3; i >= 0; --i) x = deconv_b_[i]->Forward(x, rem[i]);
    if (levels != nullptr) (*levels)[2] = x;
    return x;
  }

 private:
  std::shared_ptr<Sequential> conv_start_;
  std::shared_ptr<BasicConv> down_[4];
  std::shared_ptr<Conv2x> deconv_a_[4], conv_b_[4], deconv_b_[4];
};

struct GuidanceMaps {
  Tensor sg1, sg2, sg3, sg11, sg12, sg13, sg14, lg1, lg2;
};

// Guidance (L138-202): SGA weights at 1/3 (sg1..3, 640 ch) and 1/6 (sg11..14, 960 ch), LGA
// filters at full resolution (lg1, lg2, 75 ch).
class Guidance : public Module {
 public:
  Guidance(const Ctx& ctx, bool lga) {
    conv0_ = RegisterModule("conv0", Conv2D(ctx, 64, 16, 3, 1, 1));
    conv1_ = RegisterModule("conv1", std::make_shared<Sequential>());
    conv1_->Add(Conv2D(ctx, 16, 32, 5, 3, 2));
    conv1_->Add(Conv2D(ctx, 32, 32, 3, 1, 1));
    conv2_ = RegisterModule("conv2", Conv2D(ctx, 32, 32, 3, 1, 1));
    conv3_ = RegisterModule("conv3", Conv2D(ctx, 32, 32, 3, 1, 1));
    conv11_ = RegisterModule("conv11", std::make_shared<Sequential>());
    conv11_->Add(Conv2D(ctx, 32, 48, 3, 2, 1));
    conv11_->Add(Conv2D(ctx, 48, 48, 3, 1, 1));
    conv12_ = RegisterModule("conv12", Conv2D(ctx, 48, 48, 3, 1, 1));
    conv13_ = RegisterModule("conv13", Conv2D(ctx, 48, 48, 3, 1, 1));
    conv14_ = RegisterModule("conv14", Conv2D(ctx, 48, 48, 3, 1, 1));
    auto head = [&](int in, int out) {
      return std::make_shared<ConvLayer>(2, false, in, out, Cube(3), Cube(1), Cube(1), ctx.dtype, ctx.rng);
    };
    for (int i = 0; i < 3; ++i) sg_[i] = RegisterModule("weight_sg" + std::to_string(i + 1), head(32, 640));
    for (int i = 0; i < 4; ++i) sg_[3 + i] = RegisterModule("weight_sg1" + std::to_string(i + 1), head(48, 960));
    for (int i = 0; i < (lga ? 2 : 0); ++i) {
      lg_[i] = RegisterModule("weight_lg" + std::to_string(i + 1), std::make_shared<Sequential>());
      lg_[i]->Add(Conv2D(ctx, 16, 16, 3, 1, 1));
      lg_[i]->Add(head(16, 75));
    }
  }

  GuidanceMaps Run(const Tensor& input) {
    GuidanceMaps g;
    Tensor x = conv0_->Forward(input);
    const Tensor rem = x;
    x = conv1_->Forward(x);
    g.sg1 = sg_[0]->Forward(x);
    x = conv2_->Forward(x);
    g.sg2 = sg_[1]->Forward(x);
    x = conv3_->Forward(x);
    g.sg3 = sg_[2]->Forward(x);
    x = conv11_->Forward(x);
    g.sg11 = sg_[3]->Forward(x);
    x = conv12_->Forward(x);
    g.sg12 = sg_[4]->Forward(x);
    x = conv13_->Forward(x);
    g.sg13 = sg_[5]->Forward(x);
    x = conv14_->Forward(x);
    g.sg14 = sg_[6]->Forward(x);
    if (lg_[0] != nullptr) {
      g.lg1 = lg_[0]->Forward(rem);
      g.lg2 = lg_[1]->Forward(rem);
    }
    return g;
  }

 private:
  std::shared_ptr<BasicConv> conv0_, conv2_, conv3_, conv12_, conv13_, conv14_;
  std::shared_ptr<Sequential> conv1_, conv11_, lg_[2];
  std::shared_ptr<ConvLayer> sg_[7];
};

// SGABlock(C, refine=True) (L249-277): L1-normalised weights, SGA, BN-ReLU, 3-D conv, residual, ReLU.
class SgaBlock : public Module {
 public:
  SgaBlock(const Ctx& ctx, int channels, SgaBackward backward) : channels_(channels) {
    sga_.backward = backward;
    bn_relu_ = RegisterModule("bn_relu", std::make_shared<Sequential>());
    bn_relu_->Add(std::make_shared<GanetBatchNorm>(channels, 5, ctx.dtype));
    bn_relu_->Add(std::make_shared<layers::ReLU>());
    conv_refine_ = RegisterModule("conv_refine", Conv3D(ctx, channels, channels, 3, 1, 1, false));
  }
  Tensor Forward(const Tensor& x, const Tensor& g) {
    const int64_t n = x.size(0), h = x.size(3), w = x.size(4);
    if (g.shape() != Shape{n, 20LL * channels_, h, w}) {
      throw InvalidArgument("GANet SGABlock: guidance " + ShapeString(g.shape()) + " does not fit the volume " +
                            ShapeString(x.shape()));
    }
    // The official layout [direction][channel][tap]: groups of five consecutive channels.
    const Tensor weights = L1Normalize(g.Reshape({n, 4LL * channels_, 5, h * w}), 2).Reshape(g.shape());
    Tensor y = Sga(x, weights, sga_);
    y = conv_refine_->Forward(bn_relu_->Forward(y));
    return Relu(Add(y, x));
  }

 private:
  int channels_;
  SgaOptions sga_;
  std::shared_ptr<Sequential> bn_relu_;
  std::shared_ptr<BasicConv> conv_refine_;
};

// Sum_d d * p_d over dim 1 (DisparityRegression).
Tensor Regression(const Tensor& p) {
  const int64_t dn = p.size(1);
  return Sum(Mul(p, Tensor::Arange(dn, p.dtype()).Reshape({1, dn, 1, 1})), 1);
}

// Disp / DispAgg (L204-247): conv32x1, trilinear to (maxdisp + 1, H, W), then softmin and
// regression; DispAgg puts LGA2 before and after the softmin and L1-normalises.
class DispHead : public Module {
 public:
  DispHead(const Ctx& ctx, int max_disparity) : max_disparity_(max_disparity) {
    conv32x1_ = RegisterModule("conv32x1", std::make_shared<ConvLayer>(3, false, 32, 1, Cube(3), Cube(1), Cube(1),
                                                                       ctx.dtype, ctx.rng));
  }
  Tensor Cost(const Tensor& x) {
    const Tensor c = conv32x1_->Forward(x);
    return Squeeze(InterpolateTrilinear(c, max_disparity_ + 1, 3 * x.size(3), 3 * x.size(4), false), 1);
  }
  static Tensor Softmin(const Tensor& cost) { return Softmax(Neg(cost), 1); }
  // The distribution DispAgg regresses (signed in general: the filters are signed).
  static Tensor Aggregated(const Tensor& cost, const Tensor& lg1, const Tensor& lg2) {
    const Tensor f1 = L1Normalize(lg1, 1), f2 = L1Normalize(lg2, 1);
    Tensor x = Lga(Lga(cost, f1), f1);
    x = Softmin(x);
    x = Lga(Lga(x, f2), f2);
    return L1Normalize(x, 1);
  }

 private:
  int max_disparity_;
  std::shared_ptr<ConvLayer> conv32x1_;
};

// CostAggregation (L281-363).
class CostAggregation : public Module {
 public:
  CostAggregation(const Ctx& ctx, const GanetDeepOptions& o) {
    conv_start_ = RegisterModule("conv_start", Conv3D(ctx, 64 + 2 * o.extra_volume_channels, 32, 3, 1, 1, false));
    conv1a_ = RegisterModule("conv1a", Conv3D(ctx, 32, 48, 3, 2, 1));
    conv2a_ = RegisterModule("conv2a", Conv3D(ctx, 48, 64, 3, 2, 1));
    deconv1a_ = RegisterModule("deconv1a", std::make_shared<Conv2x>(ctx, 48, 32, true, true, false));
    deconv2a_ = RegisterModule("deconv2a", std::make_shared<Conv2x>(ctx, 64, 48, true, true));
    conv1b_ = RegisterModule("conv1b", std::make_shared<Conv2x>(ctx, 32, 48, false, true));
    conv2b_ = RegisterModule("conv2b", std::make_shared<Conv2x>(ctx, 48, 64, false, true));
    deconv1b_ = RegisterModule("deconv1b", std::make_shared<Conv2x>(ctx, 48, 32, true, true, false));
    deconv2b_ = RegisterModule("deconv2b", std::make_shared<Conv2x>(ctx, 64, 48, true, true));
    // Built but never used by the official forward; kept so official checkpoints load strictly.
    RegisterModule("deconv0b", std::make_shared<Conv2x>(ctx, 8, 8, true, true));
    const char* names[7] = {"sga1", "sga2", "sga3", "sga11", "sga12", "sga13", "sga14"};
    for (int i = 0; i < 7; ++i) {
      sga_[i] = RegisterModule(names[i], std::make_shared<SgaBlock>(ctx, i < 3 ? 32 : 48, o.sga_backward));
    }
    disp_[0] = RegisterModule("disp0", std::make_shared<DispHead>(ctx, o.max_disparity));
    disp_[1] = RegisterModule("disp1", std::make_shared<DispHead>(ctx, o.max_disparity));
    disp_[2] = RegisterModule("disp2", std::make_shared<DispHead>(ctx, o.max_disparity));
  }

  GanetOutputs Run(const Tensor& volume, const GuidanceMaps& g) {
    GanetOutputs out;
    Tensor x = conv_start_->Forward(volume);
    x = sga_[0]->Forward(x, g.sg1);
    Tensor rem0 = x;
    if (training()) out.disp0 = Regression(out.prob0 = DispHead::Softmin(disp_[0]->Cost(x)));
    x = conv1a_->Forward(x);
    x = sga_[3]->Forward(x, g.sg11);
    Tensor rem1 = x;
    x = conv2a_->Forward(x);
    const Tensor rem2 = x;
    x = deconv2a_->Forward(x, rem1);
    rem1 = x = sga_[4]->Forward(x, g.sg12);
    x = deconv1a_->Forward(x, rem0);
    rem0 = x = sga_[1]->Forward(x, g.sg2);
    if (training()) out.disp1 = Regression(out.prob1 = DispHead::Softmin(disp_[1]->Cost(x)));
    x = conv1b_->Forward(x, rem1);
    rem1 = x = sga_[5]->Forward(x, g.sg13);
    x = conv2b_->Forward(x, rem2);
    x = deconv2b_->Forward(x, rem1);
    x = sga_[6]->Forward(x, g.sg14);
    x = deconv1b_->Forward(x, rem0);
    x = sga_[2]->Forward(x, g.sg3);
    out.cost = disp_[2]->Cost(x);
    out.distribution = g.lg1.defined() ? DispHead::Aggregated(out.cost, g.lg1, g.lg2) : DispHead::Softmin(out.cost);
    out.disp2 = Regression(out.distribution);
    return out;
  }

 private:
  std::shared_ptr<BasicConv> conv_start_, conv1a_, conv2a_;
  std::shared_ptr<Conv2x> deconv1a_, deconv2a_, conv1b_, conv2b_, deconv1b_, deconv2b_;
  std::shared_ptr<SgaBlock> sga_[7];
  std::shared_ptr<DispHead> disp_[3];
};

}  // namespace

bool GanetDeepOptions::IsValid(std::string* error) const {
  std::string e;
  if (max_disparity < 12 || max_disparity > 384 || max_disparity % 12 != 0) {
    e = "max_disparity = " + std::to_string(max_disparity) + ", expected a multiple of 12 in [12, 384]";
  } else if (dtype == DType::kI64) {
    e = "dtype must be F32 or F64";
  } else if (extra_volume_channels < 0) {
    e = "extra_volume_channels = " + std::to_string(extra_volume_channels) + ", expected >= 0";
  }
  if (!e.empty() && error) *error = e;
  return e.empty();
}

struct GanetDeep::Parts {
  std::shared_ptr<Sequential> conv_start, bn_relu;
  std::shared_ptr<BasicConv> conv_x, conv_y;
  std::shared_ptr<ConvLayer> conv_refine;
  std::shared_ptr<Feature> feature;
  std::shared_ptr<Guidance> guidance;
  std::shared_ptr<CostAggregation> cost_agg;
};

GanetDeep::GanetDeep(const GanetDeepOptions& options) : options_(options), parts_(std::make_shared<Parts>()) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("GanetDeepOptions: " + error);
  Rng rng(options.seed);
  const Ctx ctx{options.dtype, &rng};
  Parts& p = *parts_;
  p.conv_start = RegisterModule("conv_start", std::make_shared<Sequential>());
  p.conv_start->Add(Conv2D(ctx, 3, 16, 3, 1, 1));
  p.conv_start->Add(Conv2D(ctx, 16, 32, 3, 1, 1));
  p.conv_x = RegisterModule("conv_x", Conv2D(ctx, 32, 32, 3, 1, 1));
  p.conv_y = RegisterModule("conv_y", Conv2D(ctx, 32, 32, 3, 1, 1));
  p.conv_refine = RegisterModule("conv_refine", std::make_shared<ConvLayer>(2, false, 32, 32, Cube(3), Cube(1),
                                                                            Cube(1), options.dtype, &rng));
  p.bn_relu = RegisterModule("bn_relu", std::make_shared<Sequential>());
  p.bn_relu->Add(std::make_shared<GanetBatchNorm>(32, 4, options.dtype));
  p.bn_relu->Add(std::make_shared<layers::ReLU>());
  p.feature = RegisterModule("feature", std::make_shared<Feature>(ctx));
  p.guidance = RegisterModule("guidance", std::make_shared<Guidance>(ctx, options.lga));
  p.cost_agg = RegisterModule("cost_agg", std::make_shared<CostAggregation>(ctx, options));
}

void GanetDeep::CheckInputs(const Tensor& left, const Tensor& right) const {
  if (!left.defined() || !right.defined() || left.dim() != 4 || left.shape() != right.shape() || left.size(1) != 3) {
    throw InvalidArgument("GanetDeep: left and right must be N x 3 x H x W of the same shape, got " +
                          (left.defined() ? ShapeString(left.shape()) : "undefined") + " and " +
                          (right.defined() ? ShapeString(right.shape()) : "undefined"));
  }
  const int64_t h = left.size(2), w = left.size(3);
  if (h % 48 != 0 || w % 48 != 0 || h == 0 || w == 0) {
    throw InvalidArgument("GanetDeep: image size " + std::to_string(w) + "x" + std::to_string(h) +
                          " must be a multiple of 48 in both sides (pad with GanetPadToMultiple)");
  }
  if (left.dtype() != options_.dtype || right.dtype() != options_.dtype) {
    throw InvalidArgument(std::string("GanetDeep: images must be ") + DTypeName(options_.dtype) + ", got " +
                          DTypeName(left.dtype()));
  }
}

void GanetDeep::CheckExtra(const Tensor& extra, const Tensor& left) const {
  const int channels = options_.extra_volume_channels;
  const Shape expected{left.size(0), channels, left.size(2) / 3, left.size(3) / 3};
  if (channels > 0 ? (!extra.defined() || extra.shape() != expected) : extra.defined()) {
    throw InvalidArgument("GanetDeep: extra volume features must be " +
                          (channels > 0 ? ShapeString(expected) : std::string("absent")) + ", got " +
                          (extra.defined() ? ShapeString(extra.shape()) : std::string("none")) +
                          " (extra_volume_channels = " + std::to_string(channels) + ")");
  }
}

GanetOutputs GanetDeep::Forward(const Tensor& left, const Tensor& right, const Tensor& extra_left,
                                const Tensor& extra_right) {
  return Run(left, right, &extra_left, &extra_right, nullptr);
}

GanetOutputs GanetDeep::Forward(const Tensor& left, const Tensor& right, const VolumeFeatureHook& hook) {
  if (!hook) throw InvalidArgument("GanetDeep: empty volume feature hook");
  return Run(left, right, nullptr, nullptr, &hook);
}

GanetOutputs GanetDeep::Run(const Tensor& left, const Tensor& right, const Tensor* extra_left,
                            const Tensor* extra_right, const VolumeFeatureHook* hook) {
  CheckInputs(left, right);
  if (hook == nullptr) {
    CheckExtra(*extra_left, left);
    CheckExtra(*extra_right, left);
  }
  const int64_t h = left.size(2), w = left.size(3);
  Parts& p = *parts_;
  std::vector<std::pair<std::string, int64_t>> macs;
  Tensor x, y, fl;
  {
    MacCounter features;
    GanetFeatureLevels levels_l, levels_r;
    fl = p.feature->Extract(left, hook ? &levels_l : nullptr);
    x = p.conv_x->Forward(fl);
    y = p.conv_y->Forward(p.feature->Extract(right, hook ? &levels_r : nullptr));
    macs.emplace_back("feature net + conv_x / conv_y (both views)", features.macs());
    Tensor el = hook ? Tensor() : *extra_left, er = hook ? Tensor() : *extra_right;
    if (hook != nullptr) {
      MacCounter extra;
      el = (*hook)(levels_l);
      er = (*hook)(levels_r);
      CheckExtra(el, left);
      CheckExtra(er, left);
      macs.emplace_back("extra volume features (both views)", extra.macs());
    }
    if (el.defined()) {
      x = Concat({x, el}, 1);
      y = Concat({y, er}, 1);
    }
  }
  const Tensor volume = ConcatCostVolume(x, y, options_.max_disparity / 3 + 1);
  x = y = Tensor();
  GuidanceMaps g;
  {
    MacCounter guidance;
    const Tensor g0 = p.conv_start->Forward(left);
    Tensor x1 = InterpolateBilinear(p.conv_refine->Forward(fl), h, w, false);
    x1 = p.bn_relu->Forward(x1);
    g = p.guidance->Run(Concat({g0, x1}, 1));
    macs.emplace_back("guidance (SGA weights, LGA filters)", guidance.macs());
  }
  fl = Tensor();
  MacCounter aggregation;
  GanetOutputs out = p.cost_agg->Run(volume, g);
  macs.emplace_back("cost aggregation (3-D hourglass, SGA, heads)", aggregation.macs());
  out.macs = std::move(macs);
  return out;
}

Tensor GanetDeep::Loss(const GanetOutputs& out, const Tensor& gt) const {
  if (!out.disp0.defined() || !out.disp1.defined() || !out.disp2.defined()) {
    throw InvalidArgument("GanetDeep::Loss: needs the three outputs of a training-mode Forward");
  }
  if (!gt.defined() || gt.shape() != out.disp2.shape()) {
    throw InvalidArgument("GanetDeep::Loss: ground truth " + (gt.defined() ? ShapeString(gt.shape()) : "undefined") +
                          " must match the disparity " + ShapeString(out.disp2.shape()));
  }
  const DType dt = out.disp2.dtype();
  Tensor mask = Tensor::Empty(gt.shape(), dt);
  Tensor target = Tensor::Empty(gt.shape(), dt);
  for (int64_t i = 0; i < gt.numel(); ++i) {
    const double v = gt.Get(i);
    const bool valid = std::isfinite(v) && v < options_.max_disparity;
    if (dt == DType::kF32) {
      mask.data<float>()[i] = valid ? 1.0f : 0.0f;
      target.data<float>()[i] = valid ? static_cast<float>(v) : 0.0f;
    } else {
      mask.data<double>()[i] = valid ? 1.0 : 0.0;
      target.data<double>()[i] = valid ? v : 0.0;
    }
  }
  const Tensor* outs[3] = {&out.disp0, &out.disp1, &out.disp2};
  Tensor loss;
  for (int i = 0; i < 3; ++i) {
    const Tensor term = MulScalar(MaskedSmoothL1(*outs[i], target, mask), kGanetLossWeights[i]);
    loss = i == 0 ? term : Add(loss, term);
  }
  return loss;
}

}  // namespace stereo::nn::models
