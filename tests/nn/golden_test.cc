// Forward outputs and gradients against PyTorch (tools/make_nn_golden.py wrote the file, in float64).
#include <cmath>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/safetensors.h"

namespace stereo::nn {
namespace {

// float64 on both sides: differences are rounding only.
constexpr double kTolerance = 1e-10;

class Golden : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    content_ = new SafetensorsContent(ReadSafetensors(std::string(STEREO_TEST_DATA_DIR) + "/nn/golden.safetensors"));
  }
  static void TearDownTestSuite() {
    delete content_;
    content_ = nullptr;
  }

  static Tensor Get(const std::string& key) {
    auto it = content_->tensors.find(key);
    if (it == content_->tensors.end()) throw InvalidArgument("golden file lacks " + key);
    return it->second.Clone();
  }

  static void ExpectClose(const Tensor& actual, const Tensor& expected, const std::string& what) {
    ASSERT_EQ(actual.shape(), expected.shape()) << what;
    double worst = 0.0;
    int64_t at = 0;
    for (int64_t i = 0; i < expected.numel(); ++i) {
      const double e = std::fabs(actual.Get(i) - expected.Get(i));
      if (!(e <= worst)) {
        worst = e;
        at = i;
      }
    }
    EXPECT_LE(worst, kTolerance * std::max(1.0, std::fabs(expected.Get(at)))) << what << " element " << at;
  }

  // Runs f on the case's inputs (grad-enabled where the file has grads), compares output and grads.
  static void Check(const std::string& name, int num_inputs, const std::function<Tensor(std::vector<Tensor>&)>& f) {
    SetNumThreads(1);
    std::vector<Tensor> in;
    for (int k = 0; k < num_inputs; ++k) {
      Tensor x = Get(name + ".in" + std::to_string(k));
      if (content_->tensors.count(name + ".grad" + std::to_string(k))) x.set_requires_grad(true);
      in.push_back(x);
    }
    Tensor out = f(in);
    ExpectClose(out, Get(name + ".out"), name + " output");
    if (!content_->tensors.count(name + ".probe")) return;
    Dot(out, Get(name + ".probe")).Backward();
    for (int k = 0; k < num_inputs; ++k) {
      const std::string key = name + ".grad" + std::to_string(k);
      if (content_->tensors.count(key)) ExpectClose(in[k].grad(), Get(key), key);
    }
  }

  static SafetensorsContent* content_;
};
SafetensorsContent* Golden::content_ = nullptr;

TEST_F(Golden, Conv2d) {
  for (ConvKernels kernels : {ConvKernels::kFast, ConvKernels::kReference}) {
    Check("conv2d", 3, [kernels](std::vector<Tensor>& v) {
      Conv2dParams p;
      p.kernels = kernels;
      p.stride = {2, 1};
      p.padding = {1, 2};
      p.dilation = {1, 2};
      return Conv2d(v[0], v[1], v[2], p);
    });
    Check("conv2d_groups", 2, [kernels](std::vector<Tensor>& v) {
      Conv2dParams p;
      p.kernels = kernels;
      p.stride = {1, 2};
      p.padding = {1, 1};
      p.groups = 2;
      return Conv2d(v[0], v[1], Tensor(), p);
    });
  }
}

TEST_F(Golden, Conv3dAndTransposed) {
  for (ConvKernels kernels : {ConvKernels::kFast, ConvKernels::kReference}) {
    Check("conv3d", 3, [kernels](std::vector<Tensor>& v) {
      Conv3dParams p;
      p.kernels = kernels;
      p.stride = {1, 2, 1};
      p.padding = {1, 0, 1};
      p.dilation = {2, 1, 1};
      return Conv3d(v[0], v[1], v[2], p);
    });
    Check("conv_transpose3d", 3, [kernels](std::vector<Tensor>& v) {
      ConvTranspose3dParams p;
      p.kernels = kernels;
      p.stride = {2, 2, 2};
      p.padding = {1, 1, 1};
      p.output_padding = {1, 1, 1};
      return ConvTranspose3d(v[0], v[1], v[2], p);
    });
  }
}

TEST_F(Golden, BatchNorm) {
  Tensor rm = Get("batchnorm_train.running_mean_before"), rv = Get("batchnorm_train.running_var_before");
  Check("batchnorm_train", 3, [&](std::vector<Tensor>& v) { return BatchNorm(v[0], v[1], v[2], rm, rv, true); });
  ExpectClose(rm, Get("batchnorm_train.running_mean_after"), "running_mean");
  ExpectClose(rv, Get("batchnorm_train.running_var_after"), "running_var");
  Tensor em = Get("batchnorm_eval.running_mean"), ev = Get("batchnorm_eval.running_var");
  Check("batchnorm_eval", 3, [&](std::vector<Tensor>& v) { return BatchNorm(v[0], v[1], v[2], em, ev, false); });
}

TEST_F(Golden, SoftmaxActivationsPooling) {
  Check("softmax", 1, [](std::vector<Tensor>& v) { return Softmax(v[0], 1); });
  Check("log_softmax", 1, [](std::vector<Tensor>& v) { return LogSoftmax(v[0], 1); });
  Check("leaky_relu_sigmoid", 1, [](std::vector<Tensor>& v) { return Sigmoid(LeakyRelu(v[0], 0.2)); });
  Check("max_pool2d", 1, [](std::vector<Tensor>& v) { return MaxPool2d(v[0], 3, 2, 1); });
  Check("upsample_nearest", 1, [](std::vector<Tensor>& v) { return UpsampleNearest2x(v[0]); });
  Check("normalize", 1, [](std::vector<Tensor>& v) { return L2NormalizeChannels(v[0]); });
  const Tensor index = Get("gather.index");
  Check("gather", 1, [&](std::vector<Tensor>& v) { return Gather(v[0], 1, index); });
}

TEST_F(Golden, Interpolation) {
  for (bool ac : {true, false}) {
    const std::string tag = ac ? "ac" : "noac";
    Check("bilinear_" + tag, 1, [ac](std::vector<Tensor>& v) { return InterpolateBilinear(v[0], 11, 6, ac); });
    Check("trilinear_" + tag, 1, [ac](std::vector<Tensor>& v) { return InterpolateTrilinear(v[0], 7, 3, 13, ac); });
    Check("grid_sample_" + tag, 2, [ac](std::vector<Tensor>& v) { return GridSample(v[0], v[1], ac); });
  }
}

TEST_F(Golden, StereoOps) {
  Check("concat_volume", 2, [](std::vector<Tensor>& v) { return ConcatCostVolume(v[0], v[1], 6); });
  Check("gwc_volume", 2, [](std::vector<Tensor>& v) { return GroupCorrelationVolume(v[0], v[1], 6, 2); });
  for (int d : {1, 2, 4, 8}) {
    Check("lsp_d" + std::to_string(d), 1, [d](std::vector<Tensor>& v) { return LspAffinity(v[0], 3, d); });
  }
}

TEST_F(Golden, Losses) {
  Check("smooth_l1", 3, [](std::vector<Tensor>& v) { return MaskedSmoothL1(v[0], v[1], v[2]); });
  Check("laplacian_ce", 3, [](std::vector<Tensor>& v) { return LaplacianCrossEntropy(LogSoftmax(v[0], 1), v[1], v[2]); });
}

}  // namespace
}  // namespace stereo::nn
