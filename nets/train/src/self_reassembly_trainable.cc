// dsr / csr as Trainables: the self-reassembling module after classical stages. For every batch
// the classical input stages (the model spec before the learned stage) run on each sample's
// images, without gradient, at [0, max_disp); the module re-assembles their output and the loss
// compares it with the ground truth over the valid pixels M = (0 < gt < max_disp):
//   dsr   smooth-L1 (beta 1) of the re-assembled disparity, mean over M
//   csr   smooth-L1 of the unimodal regression (argmax +- 5) of the softmax of the re-assembled
//         logits. Not LaC's added cross-entropy to a Laplacian around gt: the logits here are
//         fixed (a classical volume), the module can only blend them, and with that term it
//         learned to blend distant neighbours to flatten the peaked SGM distribution towards the
//         broad target, which raised the validation EPE from 1.04 to 1.74 px in 200 iterations
//         (README). The cross-entropy is logged (config laplace_scale) but not trained on.
#include "self_reassembly_trainable.h"

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/registry.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/stages/self_reassembly_stage.h"

namespace stereo::nn::train {
namespace {

constexpr int kDefaultMaxDisparity = 64;  // the input stages' range when the config sets none
constexpr int kRegressionWindow = 5;      // LaC's unimodal window, as regress(window=5)

// Sample n of a preprocessed batch tensor back to a canonical pipeline image (BGR, 8-bit scale).
Image BatchImage(const Tensor& batch, int64_t n) {
  static const float kMean[3] = {0.485f, 0.456f, 0.406f};
  static const float kStd[3] = {0.229f, 0.224f, 0.225f};
  const int64_t h = batch.size(2), w = batch.size(3);
  const float* src = batch.data<float>() + n * 3 * h * w;
  Image image;
  image.pixels.create(static_cast<int>(h), static_cast<int>(w), CV_32FC3);
  for (int64_t y = 0; y < h; ++y) {
    float* row = image.pixels.ptr<float>(static_cast<int>(y));
    for (int64_t x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) row[3 * x + (2 - c)] = (src[(c * h + y) * w + x] * kStd[c] + kMean[c]) * 255.0f;
  }
  return image;
}

class SelfReassemblyTrainable : public Trainable {
 public:
  SelfReassemblyTrainable(ReassemblyTarget target, const StageSpec& spec, const PipelineSpec& input,
                          const TrainConfig& config, uint64_t seed)
      : target_(target), laplace_scale_(config.laplace_scale) {
    const char* name = ReassemblyStageName(target);
    options_ = StageRegistry::BuildOptions<SelfReassemblyStageOptions>(name, spec.options);
    std::string error;
    if (!options_.IsValid(&error)) throw InvalidArgument(std::string(name) + ": " + error);
    max_disparity_ = config.max_disp != 0 ? config.max_disp : kDefaultMaxDisparity;
    // The order is checked on the whole chain (csr's with the regress that the loss applies);
    // the input stages then run one by one (a pipeline must end with a disparity, csr's input does not).
    PipelineSpec chain = input;
    chain.stages.push_back(spec);
    if (target == ReassemblyTarget::kLogits) {
      StageSpec regress;
      regress.name = "regress";
      chain.stages.push_back(regress);
    }
    BuildPipeline(chain, StageRegistry::Global());
    for (const StageSpec& s : input.stages) input_.push_back(StageRegistry::Global().Create(s.name, s.options));
    if (options_.weights.empty()) {
      Rng rng(seed);
      module_ = std::make_unique<refine::SelfReassembly>(options_.ToModuleOptions(), &rng);
    } else {
      module_ = LoadSelfReassembly(target, options_);  // fine-tuning from a file
      module_->Train();
    }
    PipelineSpec canonical = input;
    spec_ = canonical.ToString() + " > " + CanonicalSpec(name, options_, {"weights"});
  }

  Module& module() override { return *module_; }
  int max_disparity() const override { return max_disparity_; }
  std::string spec() const override { return spec_; }

  LossTerms Loss(const Batch& batch) override {
    const Tensor prediction = Forward(batch);
    const Tensor mask = Mask(batch.gt);
    LossTerms terms;
    if (target_ == ReassemblyTarget::kDisparity) {
      const Tensor disparity = prediction.Reshape({prediction.size(0), prediction.size(2), prediction.size(3)});
      terms.total = MaskedSmoothL1(disparity, batch.gt, mask);
      terms.parts = {{"sl1", terms.total.item()}};
      terms.disparity = disparity.Detach();
      return terms;
    }
    const Tensor prob = Softmax(prediction, 1);
    const Tensor disparity = DisparityRegression(prob, kRegressionWindow);
    const Tensor sl1 = MaskedSmoothL1(disparity, batch.gt, mask);
    const Tensor ce = LaplacianCrossEntropy(LogShifted(prob, 1e-8), batch.gt, mask, laplace_scale_);
    terms.total = sl1;
    terms.parts = {{"sl1", sl1.item()}, {"ce", ce.item()}};
    terms.disparity = disparity.Detach();
    return terms;
  }

  Tensor Predict(const Batch& batch) override {
    const Tensor prediction = Forward(batch);
    if (target_ == ReassemblyTarget::kDisparity) {
      return prediction.Reshape({prediction.size(0), prediction.size(2), prediction.size(3)});
    }
    return DisparityRegression(Softmax(prediction, 1), kRegressionWindow);
  }

 private:
  // The input stages' output of every sample (no gradient), stacked: N x C x H x W.
  Tensor Inputs(const Batch& batch) {
    const int64_t n = batch.left.size(0);
    std::vector<Tensor> values;
    Context context;
    context.num_threads = NumThreads();
    for (int64_t i = 0; i < n; ++i) {
      StereoFrame frame;
      frame.left = BatchImage(batch.left, i);
      frame.right = BatchImage(batch.right, i);
      frame.min_disparity = 0;
      frame.max_disparity = max_disparity_;
      SetNumThreads(context.num_threads);
      for (const auto& stage : input_) stage->Run(context, &frame);
      values.push_back(ReassemblyValue(target_, frame));
    }
    return n == 1 ? values[0] : Concat(values, 0);
  }

  Tensor Forward(const Batch& batch) {
    Tensor value;
    {
      NoGradGuard no_grad;
      value = Inputs(batch);
    }
    return module_->Forward(batch.left, value).value;
  }

  Tensor Mask(const Tensor& gt) const {
    std::vector<double> g = gt.ToDoubleVector();
    for (auto& v : g) v = (v > 0.0 && v < max_disparity_) ? 1.0 : 0.0;
    return Tensor::FromVector(g, gt.shape()).To(gt.dtype());
  }

  ReassemblyTarget target_;
  SelfReassemblyStageOptions options_;
  double laplace_scale_;
  int max_disparity_ = kDefaultMaxDisparity;
  std::vector<std::unique_ptr<Stage>> input_;
  std::unique_ptr<refine::SelfReassembly> module_;
  std::string spec_;
};

}  // namespace

std::unique_ptr<Trainable> MakeDsrTrainable(const StageSpec& spec, const PipelineSpec& input, const TrainConfig& config,
                                            uint64_t seed) {
  return std::make_unique<SelfReassemblyTrainable>(ReassemblyTarget::kDisparity, spec, input, config, seed);
}

std::unique_ptr<Trainable> MakeCsrTrainable(const StageSpec& spec, const PipelineSpec& input, const TrainConfig& config,
                                            uint64_t seed) {
  return std::make_unique<SelfReassemblyTrainable>(ReassemblyTarget::kLogits, spec, input, config, seed);
}

}  // namespace stereo::nn::train
