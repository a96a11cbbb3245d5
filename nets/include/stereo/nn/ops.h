// Differentiable ops on stereo::nn::Tensor. Every op records its backward rule (autograd.h) when
// an input requires grad; every op checks shapes and dtypes and throws InvalidArgument naming the
// op and the offending shapes. Inputs of one op must share a dtype (F32 or F64) unless stated.
// Layouts follow PyTorch: images N x C x H x W, volumes N x C x D x H x W.
//
// Implementation files, one per family (backward next to forward):
//   ops_elementwise.cc  arithmetic with broadcasting, activations
//   ops_reduce.cc       sum / mean / softmax / log_softmax / argmax
//   ops_shape.cc        concat / pad / permute / gather
//   ops_conv.cc         conv2d / conv3d / conv_transpose3d
//   ops_norm.cc         batch norm, channel L2 normalisation
//   ops_resample.cc     max pool, nearest 2x, bilinear / trilinear, grid_sample
//   ops_stereo.cc       concat and group-wise correlation cost volumes, LSP affinities
//   ops_loss.cc         masked smooth-L1, Laplacian cross-entropy
//   ops_lac.cc          LaC: disparity regression (full / unimodal window), fused cost
//                       re-assembly (CSR / DSR sampling), gradient scaling
#pragma once

#include <array>
#include <vector>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

// --- Elementwise (NumPy broadcasting over aligned trailing dims) ------------------------------
Tensor Add(const Tensor& a, const Tensor& b);
Tensor Sub(const Tensor& a, const Tensor& b);
Tensor Mul(const Tensor& a, const Tensor& b);
Tensor Div(const Tensor& a, const Tensor& b);
Tensor AddScalar(const Tensor& a, double s);
Tensor MulScalar(const Tensor& a, double s);
Tensor Neg(const Tensor& a);
Tensor Relu(const Tensor& a);
// In-place forms for inference: the first operand is handed over (an rvalue, e.g. another op's
// result; the argument is left empty); when no gradient is recorded and it IsSoleOwner(), the
// result is written over its buffer. The values are those of the const& form, bit for bit.
// One activation less at a time in `Relu(Add(conv(x), skip))` and conv > BN > ReLU chains.
Tensor Relu(Tensor&& a);
Tensor Add(Tensor&& a, const Tensor& b);
Tensor LeakyRelu(const Tensor& a, double negative_slope = 0.01);
Tensor Sigmoid(const Tensor& a);
Tensor Exp(const Tensor& a);
Tensor Log(const Tensor& a);    // natural log; no clamping
// log(a + shift), the same bits as Log(AddScalar(a, shift)), but the tape keeps only `a` (often
// already kept by the op that made it, e.g. a softmax) instead of a second tensor a + shift.
Tensor LogShifted(const Tensor& a, double shift);
Tensor Abs(const Tensor& a);
Tensor Square(const Tensor& a);
Tensor Sqrt(const Tensor& a);

// --- Reductions -------------------------------------------------------------------------------
Tensor Sum(const Tensor& a);                                  // all elements -> shape []
Tensor Mean(const Tensor& a);
Tensor Sum(const Tensor& a, int dim, bool keep_dim = false);
Tensor Mean(const Tensor& a, int dim, bool keep_dim = false);
Tensor Softmax(const Tensor& a, int dim);
Tensor LogSoftmax(const Tensor& a, int dim);
// Index of the largest element along dim (first on ties), I64, dim removed. Not differentiable.
Tensor Argmax(const Tensor& a, int dim);
// Sum of a * b over all elements (shapes must match) -> shape [].
Tensor Dot(const Tensor& a, const Tensor& b);

// --- Shape ------------------------------------------------------------------------------------
// Views: Tensor::Reshape, Tensor::Narrow (tensor.h).
Tensor Concat(const std::vector<Tensor>& tensors, int dim);
// Zero padding of the trailing dims, PyTorch F.pad order: {last_before, last_after,
// second_last_before, second_last_after, ...}; entries >= 0, at most 2 * rank entries.
Tensor Pad(const Tensor& a, const std::vector<int64_t>& padding, double value = 0.0);
// out.shape[i] = a.shape[perm[i]] (a copy).
Tensor Permute(const Tensor& a, const std::vector<int>& perm);
// Inserts / removes a dimension of size 1 (views).
Tensor Unsqueeze(const Tensor& a, int dim);
Tensor Squeeze(const Tensor& a, int dim);
// PyTorch torch.gather: out[..i..] = a[..index[..i..] at dim..]; index is I64 with a's rank and
// sizes <= a's in every dim except `dim`; out has index's shape. Differentiable in a.
Tensor Gather(const Tensor& a, int dim, const Tensor& index);

// --- Convolution (weights in PyTorch layout) ---------------------------------------------------
// Which code runs a convolution's forward and backward passes. kFast: stereo::nn_kernels
// (im2col + GEMM) when that target is built, else the direct loops; kReference: always the simple
// direct loops, the reference the tests compare against. Both give the same values up to float
// rounding. The choice is recorded with the op, so its backward pass uses the same code.
enum class ConvKernels { kFast, kReference };

struct Conv2dParams {
  std::array<int, 2> stride{1, 1};    // (h, w), >= 1
  std::array<int, 2> padding{0, 0};   // zero padding, >= 0
  std::array<int, 2> dilation{1, 1};  // >= 1
  int groups = 1;                     // divides in and out channels
  ConvKernels kernels = ConvKernels::kFast;
};
struct Conv3dParams {
  std::array<int, 3> stride{1, 1, 1};  // (d, h, w)
  std::array<int, 3> padding{0, 0, 0};
  std::array<int, 3> dilation{1, 1, 1};
  int groups = 1;
  ConvKernels kernels = ConvKernels::kFast;
};
struct ConvTranspose3dParams {
  std::array<int, 3> stride{1, 1, 1};
  std::array<int, 3> padding{0, 0, 0};
  std::array<int, 3> output_padding{0, 0, 0};  // < stride (or < dilation), added at the far end
  std::array<int, 3> dilation{1, 1, 1};
  int groups = 1;
  ConvKernels kernels = ConvKernels::kFast;
};
// x: N x Cin x H x W, weight: Cout x Cin/groups x kH x kW, bias: Cout or undefined.
Tensor Conv2d(const Tensor& x, const Tensor& weight, const Tensor& bias, const Conv2dParams& params = {});
// x: N x Cin x D x H x W, weight: Cout x Cin/groups x kD x kH x kW.
Tensor Conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, const Conv3dParams& params = {});
// x: N x Cin x D x H x W, weight: Cin x Cout/groups x kD x kH x kW (PyTorch ConvTranspose3d).
// Output size per dim: (in - 1) * stride - 2 * padding + dilation * (k - 1) + output_padding + 1.
Tensor ConvTranspose3d(const Tensor& x, const Tensor& weight, const Tensor& bias,
                       const ConvTranspose3dParams& params = {});

// Counts the multiply-accumulates of the convolution forward passes (Conv2d, Conv3d,
// ConvTranspose3d) that the constructing thread runs while the counter lives: a profiling aid for
// `stereo complexity`. Counters nest; each sees every convolution inside its lifetime.
class MacCounter {
 public:
  MacCounter();
  ~MacCounter();
  MacCounter(const MacCounter&) = delete;
  MacCounter& operator=(const MacCounter&) = delete;
  int64_t macs() const { return macs_; }
  void Add(int64_t macs) { macs_ += macs; }

 private:
  int64_t macs_ = 0;
};

// --- Normalisation ------------------------------------------------------------------------------
// Batch norm over dim 1 of a 4-D or 5-D input. training: normalise with the batch statistics
// (biased variance) and, when running_mean/var are defined, update them in place:
// running = (1 - momentum) * running + momentum * batch (unbiased variance for running_var).
// Not training: normalise with the running statistics. weight/bias may be undefined (no affine).
// Running statistics are F32 or match x's dtype; they are never differentiated.
Tensor BatchNorm(const Tensor& x, const Tensor& weight, const Tensor& bias, Tensor running_mean,
                 Tensor running_var, bool training, double momentum = 0.1, double eps = 1e-5);
// The same, in place when x is handed over under the rule of Relu(Tensor&&).
Tensor BatchNorm(Tensor&& x, const Tensor& weight, const Tensor& bias, Tensor running_mean, Tensor running_var,
                 bool training, double momentum = 0.1, double eps = 1e-5);
// x / max(||x||_2 over dim 1, eps), as torch.nn.functional.normalize(x, dim=1).
Tensor L2NormalizeChannels(const Tensor& x, double eps = 1e-12);

// --- Resampling -------------------------------------------------------------------------------
// 2-D max pooling of N x C x H x W; padding counts as -inf; output floor((H + 2p - k) / s) + 1.
Tensor MaxPool2d(const Tensor& x, int kernel, int stride, int padding = 0);
// Nearest-neighbour upsampling by 2 of the last two dims (4-D or 5-D input).
Tensor UpsampleNearest2x(const Tensor& x);
// Bilinear resize of N x C x H x W to out_h x out_w (PyTorch F.interpolate, mode='bilinear').
Tensor InterpolateBilinear(const Tensor& x, int64_t out_h, int64_t out_w, bool align_corners);
// Trilinear resize of N x C x D x H x W (mode='trilinear').
Tensor InterpolateTrilinear(const Tensor& x, int64_t out_d, int64_t out_h, int64_t out_w,
                            bool align_corners);
// Rows [row_begin, row_end) of InterpolateTrilinear's output (N x C x D x rows x W), bit for bit
// the same values as those rows of the whole output: inference computes a full-resolution volume
// a slab at a time. No backward: refuses an input that requires a gradient while autograd records.
Tensor InterpolateTrilinearRows(const Tensor& x, int64_t out_d, int64_t out_h, int64_t out_w, bool align_corners,
                                int64_t row_begin, int64_t row_end);
// F.grid_sample(x, grid, mode='bilinear', padding_mode='zeros'): x N x C x H x W, grid
// N x Ho x Wo x 2 holding (x, y) in [-1, 1]; output N x C x Ho x Wo. Differentiable in both.
Tensor GridSample(const Tensor& x, const Tensor& grid, bool align_corners);

// --- Stereo -----------------------------------------------------------------------------------
// Concatenation volume (GwcNet build_concat_volume): left, right N x C x H x W ->
// N x 2C x D x H x W with [left(x), right(x - d)] for x >= d and zero for x < d.
Tensor ConcatCostVolume(const Tensor& left, const Tensor& right, int num_disparities);
// Group-wise correlation (build_gwc_volume): N x G x D x H x W, the mean over the C/G channels of
// group g of left(x) * right(x - d), zero for x < d. C must be divisible by G.
Tensor GroupCorrelationVolume(const Tensor& left, const Tensor& right, int num_disparities,
                              int num_groups);
// LSP affinities: the cosine similarity of each pixel's channel-L2-normalised feature with each
// of its kernel*kernel - 1 neighbours at offsets dilation * (i - r, j - r), r = kernel / 2, taken
// in row-major order skipping the centre; zero where the neighbour is outside the image.
// x: N x C x H x W -> N x (kernel*kernel - 1) x H x W. kernel odd >= 3, dilation >= 1.
Tensor LspAffinity(const Tensor& x, int kernel, int dilation);

// --- Losses -----------------------------------------------------------------------------------
// Smooth-L1 (beta = 1, as F.smooth_l1_loss) of pred - target averaged over elements where
// mask != 0 (mask: same shape, any float dtype). Returns 0 (with zero gradient) if nothing is valid.
Tensor MaskedSmoothL1(const Tensor& pred, const Tensor& target, const Tensor& mask);
// Cross-entropy -sum_d q_d log p_d averaged over valid pixels, with the ground-truth distribution
// q_d = exp(-|d - gt| / b) / sum_d' exp(-|d' - gt| / b) over candidate disparities d = 0..D-1.
// log_prob: N x D x H x W (e.g. LogSoftmax over dim 1), gt: N x H x W, mask: N x H x W
// (non-zero = valid) or undefined (all valid).
Tensor LaplacianCrossEntropy(const Tensor& log_prob, const Tensor& gt, const Tensor& mask,
                             double b = 2.0);

// --- LaC (Local similarity pattern and Cost self-reassembling) --------------------------------
// Disparity regression of a probability volume prob: N x D x H x W -> N x H x W.
// window = 0: the soft-argmin sum_d p_d * d. window = w > 0 (the unimodal constraint): only the
// 2w + 1 bins argmax + k, k = -w..w, indices clamped to [0, D - 1] (a clamped bin repeats), their
// probabilities divided by (their sum + 1e-8), then sum p * index; argmax takes the first maximum.
// Differentiable in prob (the argmax choice is piecewise constant).
Tensor DisparityRegression(const Tensor& prob, int window);

// Cost / disparity self-reassembling (LaC Eqs. 2-4), one fused op that never materialises the
// sampled copies. value: N x C x H x W (C = D cost levels for CSR, 1 for DSR); offset:
// N x 2K x H x W in pixels, channels [dy_0 .. dy_{K-1}, dx_0 .. dx_{K-1}]; modulation: N x K x H x W.
// For node k at pixel (y, x) the official sampling convention is used: p_y = clamp(y + 1 + dy,
// 0, H - 1), p_x = clamp(x + 1 + dx, 0, W - 1), sampled bilinearly with zero padding at
// u = p * size / (size - 1) - 0.5 (grid_sample, align_corners = false, of p / (size - 1) * 2 - 1;
// a size of 1 samples its one pixel). out[c] = sum_k m_k v_k[c] / (sum_k m_k + 1e-8).
// K >= 1. Differentiable in all three inputs (clamp passes the gradient on [0, size - 1]).
Tensor CostReassemble(const Tensor& value, const Tensor& offset, const Tensor& modulation);
// Rows [row_begin, row_end) of CostReassemble's output (N x C x rows x W), bit for bit those rows
// of the whole output (the offsets and modulations are the whole maps; samples may come from any
// row of value). Inference only: refuses inputs that require a gradient while autograd records.
Tensor CostReassembleRows(const Tensor& value, const Tensor& offset, const Tensor& modulation, int64_t row_begin,
                          int64_t row_end);
// The mass of a distribution prob (N x D x H x W) around its first maximum: sum of prob[k] for k
// in [arg - reach, arg + reach] clipped to [0, D - 1] (reach = window, or D for window = 0: the
// whole mass), summed in increasing k, clamped to [0, 1]. N x H x W; no backward (a confidence).
Tensor WindowMass(const Tensor& prob, int window);

// Identity in the forward pass; the backward pass multiplies the gradient by `scale`. Used for
// the official LaC offset convolutions, whose backward hooks scale their input / weight / bias
// gradients by 0.01.
Tensor ScaleGradient(const Tensor& x, double scale);

}  // namespace stereo::nn
