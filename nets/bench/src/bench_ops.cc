// bench-nn, non-convolution ops: the fused LSP op, the GwcNet cost volumes, trilinear upsampling of
// the cost volume, softmax over disparities, grid_sample and elementwise ops, at the shapes
// LaC-GwcNet runs at 256x512 input (features at 1/4 resolution: 64 x 128).
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "bench_internal.h"
#include "stereo/base/buffer_allocator.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn::kernels::internal {
namespace {

using Forward = std::function<Tensor(const std::vector<Tensor>&)>;

struct OpCase {
  std::string name, shape;
  std::vector<Tensor> inputs;
  Forward forward;
  int grad_inputs = -1;  // the first this many inputs are differentiated; -1: all
};

double Bytes(const Tensor& t) { return static_cast<double>(t.nbytes()); }

OpResult Run(const OpCase& c, int runs) {
  OpResult r;
  r.name = c.name;
  r.shape = c.shape;
  Tensor y;
  r.fwd_ms = MedianMs(runs, [&] {
    NoGradGuard no_grad;
    y = Tensor();  // the previous output goes back to the pool before the next one is allocated
    y = c.forward(c.inputs);
  }, &r.fwd_cpu_ms);
  const Shape out_shape = y.shape();
  double in_bytes = 0;
  for (const Tensor& t : c.inputs) in_bytes += Bytes(t);
  r.fwd_gbps = (in_bytes + Bytes(y)) / (r.fwd_ms * 1e6);
  y = Tensor();
  // Backward: the recorded rule alone, from a fixed output gradient to the input gradients.
  std::vector<Tensor> leaves;
  for (const Tensor& t : c.inputs) {
    const bool differentiate = c.grad_inputs < 0 || static_cast<int>(leaves.size()) < c.grad_inputs;
    leaves.push_back(t.Detach().set_requires_grad(differentiate));
  }
  Rng rng(7);
  Tensor dy = Tensor::Rand(out_shape, -1.0, 1.0, &rng);
  {
    Tensor out = c.forward(leaves);
    const BackwardFn backward = RecordedBackward(out);
    out = Tensor();
    std::vector<Tensor> grads;
    r.bwd_ms = MedianMs(runs, [&] {
      grads.clear();
      grads = backward(dy);
    }, &r.bwd_cpu_ms);
  }
  // Reads dy and the saved inputs, writes one gradient per input.
  r.bwd_gbps = (Bytes(dy) + 2 * in_bytes) / (r.bwd_ms * 1e6);
  return r;
}

}  // namespace

void RunOpBenches(const BenchOptions& options, std::vector<OpResult>* results) {
  const long scale = options.quick ? 4 : 1;
  const long fh = 64 / scale, fw = 128 / scale;   // 1/4-resolution features
  const long ih = 256 / scale, iw = 512 / scale;  // full resolution
  const long disp = 48 / scale;                   // cost-volume disparities at 1/4 (192 / 4)
  const auto wanted = [&](const std::string& name) { return options.only.empty() || options.only == name; };
  Rng rng(3);
  auto rand = [&](const Shape& s, double lo = -1.0, double hi = 1.0) { return Tensor::Rand(s, lo, hi, &rng); };
  std::vector<OpCase> cases;

  // LaC's LSP: 3x3 neighbourhoods at dilations 1, 2, 4, 8 of the 64-channel embeddings
  // (embedding_l2/l3/l4 feed to_sf_l*.sfc_conv1..4, which take the 8 affinities of one dilation).
  for (int dilation : {1, 2, 4, 8}) {
    const std::string name = "lsp_k3_d" + std::to_string(dilation);
    if (!wanted(name)) continue;
    cases.push_back({name, Dims({1, 64, fh, fw}) + " -> " + Dims({1, 8, fh, fw}) + " k3 d" + std::to_string(dilation),
                     {rand({1, 64, fh, fw})},
                     [dilation](const std::vector<Tensor>& in) { return LspAffinity(in[0], 3, dilation); }});
  }
  if (wanted("gwc_volume_g40")) {
    cases.push_back({"gwc_volume_g40", "2x " + Dims({1, 320, fh, fw}) + " -> " + Dims({1, 40, disp, fh, fw}),
                     {rand({1, 320, fh, fw}), rand({1, 320, fh, fw})},
                     [disp](const std::vector<Tensor>& in) {
                       return GroupCorrelationVolume(in[0], in[1], static_cast<int>(disp), 40);
                     }});
  }
  if (wanted("concat_volume_c12")) {
    cases.push_back({"concat_volume_c12", "2x " + Dims({1, 12, fh, fw}) + " -> " + Dims({1, 24, disp, fh, fw}),
                     {rand({1, 12, fh, fw}), rand({1, 12, fh, fw})},
                     [disp](const std::vector<Tensor>& in) {
                       return ConcatCostVolume(in[0], in[1], static_cast<int>(disp));
                     }});
  }
  if (wanted("trilinear_up4")) {
    cases.push_back({"trilinear_up4", Dims({1, 1, disp, fh, fw}) + " -> " + Dims({1, 1, 4 * disp, ih, iw}) +
                                          " align_corners=0",
                     {rand({1, 1, disp, fh, fw})},
                     [=](const std::vector<Tensor>& in) {
                       return InterpolateTrilinear(in[0], 4 * disp, ih, iw, false);
                     }});
  }
  if (wanted("softmax_d192")) {
    cases.push_back({"softmax_d192", Dims({1, 4 * disp, ih, iw}) + " dim 1", {rand({1, 4 * disp, ih, iw}, -5, 5)},
                     [](const std::vector<Tensor>& in) { return Softmax(in[0], 1); }});
  }
  if (wanted("log_softmax_d192")) {
    cases.push_back({"log_softmax_d192", Dims({1, 4 * disp, ih, iw}) + " dim 1",
                     {rand({1, 4 * disp, ih, iw}, -5, 5)},
                     [](const std::vector<Tensor>& in) { return LogSoftmax(in[0], 1); }});
  }
  // GwcNet's disparity regression reduces the probabilities over the disparity dim.
  if (wanted("sum_d192")) {
    cases.push_back({"sum_d192", Dims({1, 4 * disp, ih, iw}) + " dim 1", {rand({1, 4 * disp, ih, iw})},
                     [](const std::vector<Tensor>& in) { return Sum(in[0], 1); }});
  }
  // LaC's refinement samples the full-resolution disparity at 2 learned offsets per pixel: grid
  // points at each pixel's own position plus a uniform offset of up to +-3 pixels (align_corners).
  if (wanted("grid_sample_disp")) {
    Tensor grid = Tensor::Empty({1, ih, 2 * iw, 2});
    float* pg = grid.data<float>();
    for (long y = 0; y < ih; ++y)
      for (long x = 0; x < 2 * iw; ++x) {
        const double sx = static_cast<double>(x / 2) + rng.Uniform(-3.0, 3.0);
        const double sy = static_cast<double>(y) + rng.Uniform(-3.0, 3.0);
        pg[(y * 2 * iw + x) * 2] = static_cast<float>(sx / static_cast<double>(iw - 1) * 2.0 - 1.0);
        pg[(y * 2 * iw + x) * 2 + 1] = static_cast<float>(sy / static_cast<double>(ih - 1) * 2.0 - 1.0);
      }
    cases.push_back({"grid_sample_disp", Dims({1, 1, ih, iw}) + " grid " + Dims({1, ih, 2 * iw, 2}) +
                                             " (own pixel +-3 px) align_corners=1",
                     {rand({1, 1, ih, iw}, 0, 48), grid},
                     [](const std::vector<Tensor>& in) { return GridSample(in[0], in[1], true); }});
  }
  // Elementwise ops on a 3-D hourglass activation (they dominate training at full resolution).
  const Shape act{1, 32, disp, fh, fw};
  if (wanted("relu_3d")) {
    cases.push_back({"relu_3d", Dims({1, 32, disp, fh, fw}), {rand(act)},
                     [](const std::vector<Tensor>& in) { return Relu(in[0]); }});
  }
  // CSR/DSR's modulation: a sigmoid on learned scores.
  if (wanted("sigmoid_3d")) {
    cases.push_back({"sigmoid_3d", Dims({1, 32, disp, fh, fw}), {rand(act, -6, 6)},
                     [](const std::vector<Tensor>& in) { return Sigmoid(in[0]); }});
  }
  if (wanted("add_3d")) {
    cases.push_back({"add_3d", "2x " + Dims({1, 32, disp, fh, fw}), {rand(act), rand(act)},
                     [](const std::vector<Tensor>& in) { return Add(in[0], in[1]); }});
  }
  if (wanted("mul_bcast_3d")) {
    cases.push_back({"mul_bcast_3d", Dims({1, 32, disp, fh, fw}) + " * " + Dims({1, 32, 1, 1, 1}),
                     {rand(act), rand({1, 32, 1, 1, 1})},
                     [](const std::vector<Tensor>& in) { return Mul(in[0], in[1]); }});
  }
  // Batch norm in training mode (batch statistics, running-stat update) after every 3-D conv.
  if (wanted("batchnorm3d_train")) {
    Tensor running_mean = Tensor::Zeros({32}), running_var = Tensor::Ones({32});
    cases.push_back({"batchnorm3d_train", Dims({1, 32, disp, fh, fw}) + " affine, batch statistics",
                     {rand(act), rand({32}, 0.5, 1.5), rand({32})},
                     [running_mean, running_var](const std::vector<Tensor>& in) {
                       return BatchNorm(in[0], in[1], in[2], running_mean, running_var, true, 0.1, 1e-5);
                     }});
  }
  // Feature concatenation (GwcNet's 320-channel gwc features from three stages).
  if (wanted("concat_features")) {
    cases.push_back({"concat_features", Dims({1, 64, fh, fw}) + " + 2x " + Dims({1, 128, fh, fw}) + " dim 1",
                     {rand({1, 64, fh, fw}), rand({1, 128, fh, fw}), rand({1, 128, fh, fw})},
                     [](const std::vector<Tensor>& in) { return Concat({in[0], in[1], in[2]}, 1); }});
  }
  if (wanted("l2norm_features")) {
    cases.push_back({"l2norm_features", Dims({1, 64, fh, fw}) + " over channels", {rand({1, 64, fh, fw})},
                     [](const std::vector<Tensor>& in) { return L2NormalizeChannels(in[0]); }});
  }
  if (wanted("bilinear_up4")) {
    cases.push_back({"bilinear_up4", Dims({1, 8, fh, fw}) + " -> " + Dims({1, 8, ih, iw}) + " align_corners=0",
                     {rand({1, 8, fh, fw})},
                     [ih, iw](const std::vector<Tensor>& in) { return InterpolateBilinear(in[0], ih, iw, false); }});
  }
  // Losses at full resolution: GwcNet's masked smooth-L1 (valid where 0 < gt < 192) and the
  // Laplacian cross-entropy over 192 disparities; only the prediction is differentiated.
  if (wanted("smooth_l1_masked") || wanted("laplacian_ce_d192")) {
    Tensor gt = rand({1, ih, iw}, -20, 4 * disp + 20);
    Tensor mask = Tensor::Empty({1, ih, iw});
    for (long i = 0; i < ih * iw; ++i) {
      const float g = gt.data<float>()[i];
      mask.data<float>()[i] = g > 0 && g < 4 * disp ? 1.0f : 0.0f;
    }
    if (wanted("smooth_l1_masked")) {
      cases.push_back({"smooth_l1_masked", Dims({1, ih, iw}) + " mask 0<gt<" + std::to_string(4 * disp),
                       {rand({1, ih, iw}, 0, 4 * disp), gt, mask},
                       [](const std::vector<Tensor>& in) { return MaskedSmoothL1(in[0], in[1], in[2]); }, 1});
    }
    if (wanted("laplacian_ce_d192")) {
      cases.push_back({"laplacian_ce_d192", Dims({1, 4 * disp, ih, iw}) + " log-probabilities, b=2",
                       {LogSoftmax(rand({1, 4 * disp, ih, iw}, -5, 5), 1), gt, mask},
                       [](const std::vector<Tensor>& in) { return LaplacianCrossEntropy(in[0], in[1], in[2], 2.0); }, 1});
    }
  }
  for (const OpCase& c : cases) {
    results->push_back(Run(c, options.runs));
    ReleaseCachedBuffers();  // each op starts from the same empty pool
  }
}

}  // namespace stereo::nn::kernels::internal
