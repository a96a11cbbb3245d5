#include "stereo/nn/models/lac_gwcnet.h"

#include <algorithm>

#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {
namespace {

std::shared_ptr<Sequential> ConvBnRelu3d(int in, int out, int stride, Rng* rng) {
  auto seq = std::make_shared<Sequential>();
  seq->Add(ConvBn3d(in, out, 3, stride, 1, rng));
  seq->Add(MakeRelu());
  return seq;
}

std::shared_ptr<Sequential> DeconvBn3d(int in, int out, Rng* rng) {
  ConvTranspose3dOptions o;
  o.in_channels = in;
  o.out_channels = out;
  o.kernel = {3, 3, 3};
  o.stride = {2, 2, 2};
  o.padding = {1, 1, 1};
  o.output_padding = {1, 1, 1};
  o.bias = false;
  auto seq = std::make_shared<Sequential>();
  seq->Add(std::make_shared<layers::ConvTranspose3d>(o, rng));
  BatchNormOptions bn;
  bn.num_features = out;
  seq->Add(std::make_shared<layers::BatchNorm3d>(bn));
  return seq;
}

// GwcNet's hourglass (official hourglass_gwcnet): two stride-2 stages down, two transposed
// convolutions up, 1x1 "redir" skips. Input depth, height and width must be multiples of 4.
class Hourglass : public Module {
 public:
  Hourglass(int c, Rng* rng) {
    conv1_ = RegisterModule("conv1", ConvBnRelu3d(c, 2 * c, 2, rng));
    conv2_ = RegisterModule("conv2", ConvBnRelu3d(2 * c, 2 * c, 1, rng));
    conv3_ = RegisterModule("conv3", ConvBnRelu3d(2 * c, 4 * c, 2, rng));
    conv4_ = RegisterModule("conv4", ConvBnRelu3d(4 * c, 4 * c, 1, rng));
    conv5_ = RegisterModule("conv5", DeconvBn3d(4 * c, 2 * c, rng));
    conv6_ = RegisterModule("conv6", DeconvBn3d(2 * c, c, rng));
    redir1_ = RegisterModule("redir1", ConvBn3d(c, c, 1, 1, 0, rng));
    redir2_ = RegisterModule("redir2", ConvBn3d(2 * c, 2 * c, 1, 1, 0, rng));
  }
  Tensor Forward(const Tensor& x) override {
    Tensor c2 = conv2_->Forward(conv1_->Forward(x));
    Tensor c4 = conv4_->Forward(conv3_->Forward(c2));
    Tensor c5 = Relu(Add(conv5_->Forward(c4), redir2_->Forward(c2)));
    c2 = c4 = Tensor();
    return Relu(Add(conv6_->Forward(c5), redir1_->Forward(x)));
  }

 private:
  std::shared_ptr<Module> conv1_, conv2_, conv3_, conv4_, conv5_, conv6_, redir1_, redir2_;
};

std::shared_ptr<Sequential> Classifier(Rng* rng) {
  auto seq = std::make_shared<Sequential>();
  seq->Add(ConvBn3d(32, 32, 3, 1, 1, rng));
  seq->Add(MakeRelu());
  Conv3dOptions o;
  o.in_channels = 32;
  o.out_channels = 1;
  o.kernel = {3, 3, 3};
  o.padding = {1, 1, 1};
  o.bias = false;
  seq->Add(std::make_shared<layers::Conv3d>(o, rng));
  return seq;
}

}  // namespace

const char* RefineModeName(RefineMode mode) {
  switch (mode) {
    case RefineMode::kNone: return "none";
    case RefineMode::kConvNet: return "convnet";
    case RefineMode::kDsr: return "dsr";
    case RefineMode::kCsr: return "csr";
  }
  return "?";
}

bool LacGwcNetOptions::IsValid(std::string* error) const {
  std::string e;
  if (max_disparity < 4 || max_disparity > 1024 || max_disparity % 4 != 0) {
    e = "maxdisp must be a multiple of 4 in 4..1024 (got " + std::to_string(max_disparity) + ")";
  } else if ((refine == RefineMode::kCsr || refine == RefineMode::kDsr) && (nodes < 1 || nodes > 16)) {
    e = "n (CSR / DSR neighbours) must be in 1..16 (got " + std::to_string(nodes) + ")";
  }
  if (!e.empty()) {
    if (error != nullptr) *error = e;
    return false;
  }
  return features.IsValid(error);
}

LacGwcNet::LacGwcNet(const LacGwcNetOptions& options, Rng* rng) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("LacGwcNet: " + error);
  features_ = RegisterModule("feature_extraction", std::make_shared<FeatureExtraction>(options.features, rng));
  auto d0 = std::make_shared<Sequential>();
  d0->Add(ConvBn3d(64, 32, 3, 1, 1, rng));
  d0->Add(MakeRelu());
  d0->Add(ConvBn3d(32, 32, 3, 1, 1, rng));
  d0->Add(MakeRelu());
  dres0_ = RegisterModule("dres0", d0);
  auto d1 = std::make_shared<Sequential>();
  d1->Add(ConvBn3d(32, 32, 3, 1, 1, rng));
  d1->Add(MakeRelu());
  d1->Add(ConvBn3d(32, 32, 3, 1, 1, rng));
  dres1_ = RegisterModule("dres1", d1);
  dres2_ = RegisterModule("dres2", std::make_shared<Hourglass>(32, rng));
  dres3_ = RegisterModule("dres3", std::make_shared<Hourglass>(32, rng));
  dres4_ = RegisterModule("dres4", std::make_shared<Hourglass>(32, rng));
  for (int k = 0; k < 3; ++k) classif_[k] = RegisterModule("classif" + std::to_string(k + 1), Classifier(rng));
  if (options.refine == RefineMode::kCsr || options.refine == RefineMode::kDsr) {
    refine::SelfReassemblyOptions r;
    r.nodes = options.nodes;
    reassembly_ = RegisterModule("refine_module", std::make_shared<refine::SelfReassembly>(r, rng));
  } else if (options.refine == RefineMode::kConvNet) {
    convnet_ = RegisterModule("refine_module", std::make_shared<refine::ConvNetRefinement>(rng));
  }
  InitializeLikePsmNet(this, rng);
}

Tensor LacGwcNet::Segment(const char* name, const Tensor& input, const std::function<Tensor(const Tensor&)>& f) const {
  if (!recompute_ || !training() || !GradEnabled()) return f(input);
  return Recompute(name, [f](const std::vector<Tensor>& v) { return f(v[0]); }, {input});
}

bool LacGwcNet::LeanInference() const {
  return !training() && !keep_volumes_ && !keep_intermediates_ && !GradEnabled();
}

void LacGwcNet::RegressInSlabs(int64_t n, int64_t h, int64_t w,
                               const std::function<Tensor(int64_t, int64_t)>& logits_rows, Tensor* out_disparity,
                               Tensor* out_confidence) const {
  const int64_t d = options_.max_disparity;
  const int64_t auto_rows = std::max<int64_t>(1, (int64_t{32} << 20) / (n * d * w * int64_t{sizeof(float)}));
  const int64_t rows = slab_rows_ > 0 ? slab_rows_ : auto_rows;
  *out_disparity = Tensor::Empty({n, h, w});
  *out_confidence = Tensor::Empty({n, h, w});
  float* disparity = out_disparity->data<float>();
  float* confidence = out_confidence->data<float>();
  for (int64_t y0 = 0; y0 < h; y0 += rows) {
    const int64_t y1 = std::min(h, y0 + rows);
    // Softmax, regression and the window mass act per pixel: a slab's values are those rows of
    // the whole-volume path, bit for bit.
    Tensor prob = Softmax(logits_rows(y0, y1), 1);
    const Tensor slab_disparity = DisparityRegression(prob, options_.window());
    const Tensor slab_confidence = WindowMass(prob, options_.window());
    prob = Tensor();
    const int64_t slab = (y1 - y0) * w;
    for (int64_t b = 0; b < n; ++b) {
      std::copy_n(slab_disparity.data<float>() + b * slab, slab, disparity + b * h * w + y0 * w);
      std::copy_n(slab_confidence.data<float>() + b * slab, slab, confidence + b * h * w + y0 * w);
    }
  }
}

Tensor LacGwcNet::Head(int k, const Tensor& aggregated, int64_t h, int64_t w, LacGwcNetOutput* out) {
  Module* classif = classif_[k].get();
  Tensor low = Segment("classif", aggregated, [classif](const Tensor& x) { return classif->Forward(x); });
  // low: N x 1 x D/4 x H/4 x W/4
  const int64_t n = low.size(0), d = options_.max_disparity;
  if (k == 2 && keep_intermediates_) out->head3_low = low.Reshape({n, low.size(2), low.size(3), low.size(4)});
  if (LeanInference()) {
    out->probabilities.push_back(Tensor());
    if (options_.refine == RefineMode::kCsr) {
      // CSR samples the logits anywhere in the image: they are kept whole; the head's own
      // distribution is not needed (the refined one replaces it).
      out->logits.push_back(InterpolateTrilinear(low, d, h, w, true).Reshape({n, d, h, w}));
      out->disparities.push_back(Tensor());
      return Tensor();
    }
    out->logits.push_back(Tensor());
    Tensor disparity;
    RegressInSlabs(n, h, w, [&](int64_t y0, int64_t y1) {
      return InterpolateTrilinearRows(low, d, h, w, true, y0, y1).Reshape({n, d, y1 - y0, w});
    }, &disparity, &out->confidence);
    out->disparities.push_back(disparity);
    return disparity;
  }
  Tensor logits = InterpolateTrilinear(low, d, h, w, true).Reshape({n, d, h, w});
  low = Tensor();
  Tensor prob = Softmax(logits, 1);
  Tensor disparity = DisparityRegression(prob, options_.window());
  // A training forward without kept volumes drops the logits of heads 1 and 2 here (only CSR
  // reads logits, those of head 3): the loss reads the probabilities, and each dropped volume is
  // a full-resolution D x H x W tensor less at the peak.
  const bool logits_needed = keep_volumes_ || k == 2 || !training();
  out->logits.push_back(logits_needed ? logits : Tensor());
  out->probabilities.push_back(prob);
  out->disparities.push_back(disparity);
  return disparity;
}

LacGwcNetOutput LacGwcNet::Run(const Tensor& left, const Tensor& right) {
  if (left.dim() != 4 || left.size(1) != 3 || left.shape() != right.shape() || left.size(2) % 16 != 0 ||
      left.size(3) % 16 != 0) {
    throw InvalidArgument("LacGwcNet: left " + ShapeString(left.shape()) + " and right " + ShapeString(right.shape()) +
                          " must both be N x 3 x H x W with H and W multiples of 16");
  }
  const int64_t h = left.size(2), w = left.size(3);
  LacGwcNetOutput out;
  // The CSR / DSR offsets depend on the left image alone: predicting them first runs the U-Net
  // while no cost volume is alive, so its activations do not add to the peak.
  refine::Reassembled sampling;
  if (reassembly_ != nullptr) {
    MacCounter macs;
    sampling = reassembly_->Predict(left);
    out.macs.emplace_back("refinement U-Net + offset convs", macs.macs());
  }
  Tensor cost0;
  {
    MacCounter macs;
    FeatureOutput fl, fr;
    if (keep_intermediates_) {
      fl = features_->Extract(left);
      fr = features_->Extract(right);
    } else {
      FeatureExtraction* features = features_.get();
      auto extract = [features](const Tensor& image) { return features->Extract(image).feature; };
      fl.feature = Segment("feature_extraction", left, extract);
      fr.feature = Segment("feature_extraction", right, extract);
    }
    if (keep_intermediates_) {
      out.left_feature = fl.feature;
      out.right_feature = fr.feature;
      out.left_lsp = fl.lsp_parts;
    }
    out.macs.emplace_back("feature extraction (both views)", macs.macs());
    MacCounter aggregation;
    Tensor volume = ConcatCostVolume(fl.feature, fr.feature, options_.max_disparity / 4);
    fl = FeatureOutput();
    fr = FeatureOutput();
    Module* dres0 = dres0_.get();
    Module* dres1 = dres1_.get();
    if (LeanInference()) {
      cost0 = dres0->ForwardConsuming(std::move(volume));  // the volume goes after dres0's first conv
    } else {
      cost0 = Segment("dres0", volume, [dres0](const Tensor& x) { return dres0->Forward(x); });
      volume = Tensor();
    }
    cost0 = Segment("dres1", cost0, [dres1](const Tensor& x) { return Add(dres1->Forward(x), x); });
    out.macs.emplace_back("cost volume, dres0 + dres1", aggregation.macs());
  }
  Tensor pred3;
  {
    MacCounter hourglasses, heads_total;
    int64_t heads = 0;
    auto head = [&](int k, const Tensor& agg) {
      const int64_t before = heads_total.macs();
      Tensor d = Head(k, agg, h, w, &out);
      heads += heads_total.macs() - before;
      return d;
    };
    auto hourglass = [this](Module* m, const Tensor& x) {
      return Segment("hourglass", x, [m](const Tensor& v) { return m->Forward(v); });
    };
    Tensor out1 = hourglass(dres2_.get(), cost0);
    cost0 = Tensor();
    Tensor out2 = hourglass(dres3_.get(), out1);
    if (training()) head(0, out1);
    out1 = Tensor();
    Tensor out3 = hourglass(dres4_.get(), out2);
    if (training()) head(1, out2);
    out2 = Tensor();
    pred3 = head(2, out3);
    out3 = Tensor();
    out.macs.emplace_back("hourglasses (3)", hourglasses.macs() - heads);
    out.macs.emplace_back(training() ? "classifiers (3)" : "classifier 3", heads);
  }
  out.disparity = pred3;
  MacCounter refinement;
  switch (options_.refine) {
    case RefineMode::kNone:
      break;
    case RefineMode::kCsr: {
      // Lean inference holds only the logits whole; the whole-volume path (kept volumes,
      // training) holds two full-resolution volumes at a time: the logits and the re-assembled
      // logits, then the re-assembled logits and their softmax.
      if (LeanInference()) {
        RegressInSlabs(left.size(0), h, w, [&](int64_t y0, int64_t y1) {
          return CostReassembleRows(out.logits.back(), sampling.offset, sampling.modulation, y0, y1);
        }, &out.refined, &out.confidence);
        out.logits.back() = Tensor();
        out.offset = sampling.offset;
        out.modulation = sampling.modulation;
        break;
      }
      if (!keep_volumes_ && !training()) out.probabilities.back() = Tensor();  // the loss reads it
      Tensor reassembled = CostReassemble(out.logits.back(), sampling.offset, sampling.modulation);
      if (!keep_volumes_) out.logits.back() = Tensor();
      out.refined_probability = Softmax(reassembled, 1);
      out.refined_logits = keep_volumes_ ? reassembled : Tensor();
      reassembled = Tensor();
      out.refined = DisparityRegression(out.refined_probability, options_.window());
      out.offset = sampling.offset;
      out.modulation = sampling.modulation;
      break;
    }
    case RefineMode::kDsr: {
      if (!keep_volumes_) {
        out.logits.back() = Tensor();
        if (!training()) out.probabilities.back() = Tensor();
      }
      out.refined = CostReassemble(pred3.Reshape({pred3.size(0), 1, h, w}), sampling.offset, sampling.modulation)
                        .Reshape({pred3.size(0), h, w});
      out.offset = sampling.offset;
      out.modulation = sampling.modulation;
      break;
    }
    case RefineMode::kConvNet:
      if (!keep_volumes_) {
        out.logits.back() = Tensor();
        if (!training()) out.probabilities.back() = Tensor();
      }
      out.refined = convnet_->Forward(left, right, pred3.Reshape({pred3.size(0), 1, h, w}))
                        .Reshape({pred3.size(0), h, w});
      break;
  }
  if (options_.refine == RefineMode::kConvNet) out.macs.emplace_back("refinement (convnet)", refinement.macs());
  if (out.refined.defined()) out.disparity = out.refined;
  return out;
}

Tensor LacGwcNet::Infer(const Tensor& left, const Tensor& right) {
  if (left.dim() != 4 || left.shape() != right.shape()) {
    throw InvalidArgument("LacGwcNet::Infer: left " + ShapeString(left.shape()) + " and right " +
                          ShapeString(right.shape()) + " must be N x 3 x H x W of the same size");
  }
  const PaddedPair padded = PadToMultipleOf16(left, right);
  return padded.Crop(Run(padded.left, padded.right).disparity);
}

PaddedPair PadToMultipleOf16(const Tensor& left, const Tensor& right) {
  PaddedPair p;
  p.height = left.size(2);
  p.width = left.size(3);
  const int64_t ph = (16 - p.height % 16) % 16, pw = (16 - p.width % 16) % 16;
  p.left = ph || pw ? Pad(left, {0, pw, 0, ph}) : left;
  p.right = ph || pw ? Pad(right, {0, pw, 0, ph}) : right;
  return p;
}

Tensor PaddedPair::Crop(const Tensor& map) const {
  if (map.size(1) == height && map.size(2) == width) return map;
  return map.Narrow(1, 0, height).Narrow(2, 0, width);
}

Tensor PreprocessRgb8(const uint8_t* rgb, int64_t height, int64_t width, int64_t row_stride_bytes) {
  static const float kMean[3] = {0.485f, 0.456f, 0.406f};
  static const float kStd[3] = {0.229f, 0.224f, 0.225f};
  Tensor out = Tensor::Empty({1, 3, height, width});
  float* p = out.data<float>();
  for (int64_t y = 0; y < height; ++y) {
    const uint8_t* row = rgb + y * row_stride_bytes;
    for (int64_t x = 0; x < width; ++x) {
      for (int c = 0; c < 3; ++c) {
        p[(c * height + y) * width + x] = (static_cast<float>(row[3 * x + c]) / 255.0f - kMean[c]) / kStd[c];
      }
    }
  }
  return out;
}

}  // namespace stereo::nn::models
