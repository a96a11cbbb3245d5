// stereo::nn::kernels — fast CPU convolution and GEMM kernels for the CNN backend.
//
// Pure functions on contiguous row-major buffers; no tensor type. The autograd layer (stereo::nn)
// wraps them as ops. Layouts and semantics are PyTorch's, so weights load unchanged:
//   conv2d            x: N x C x H x W        w: K x C/groups x R x S          y: N x K x OH x OW
//   conv3d            x: N x C x D x H x W    w: K x C/groups x T x R x S      y: N x K x OD x OH x OW
//   conv_transpose3d  x: N x C x D x H x W    w: C x K/groups x T x R x S      y: N x K x OD x OH x OW
// (C = input channels, K = output channels; T, R, S = kernel depth, height, width.)
//
// Output sizes (per spatial dim, integer division rounding down, as torch.nn.Conv*d):
//   conv:            out = (in + 2*pad - dilation*(kernel-1) - 1) / stride + 1
//   conv_transpose:  out = (in-1)*stride - 2*pad + dilation*(kernel-1) + output_padding + 1
//
// Semantics, with x/y/w as above (conv, groups = 1):
//   y[n,k,o] = bias[k] + sum_{c,t} w[k,c,t] * x[n,c, o*stride - pad + t*dilation]   (out-of-range x = 0)
// BackwardData computes dx = (d y / d x)^T dy; BackwardWeight computes dw (and dbias = sum of dy
// over n and space). Every function OVERWRITES its output (no accumulation into it).
//
// Usage:
//   Conv3dShape s; s.n = 1; s.c = 32; s.d = 48; s.h = 64; s.w = 128; s.k = 32;
//   s.t = s.r = s.s = 3; s.pad_d = s.pad_h = s.pad_w = 1;
//   std::vector<float> y(s.OutputSize());
//   Conv3dForward(s, x.data(), w.data(), bias.data(), y.data());
//
// Implementation. Float on AVX2+FMA CPUs (every pass): implicit GEMM without im2col — each work
// item copies the input region its output tile reads into a per-thread zero-padded slab (strided
// dimensions split into residue classes, depth taps kept in a ring of planes) and register-blocked
// micro-kernels read the taps straight from it: 4x24 (output channels x pixels) for forward, 6x16
// (weight rows x output channels) for backward-weight; 8x48 (4x64 for a row's last 49-64 pixels)
// and 6x64 / 12x32 with AVX-512 (same bits).
// Contiguous output rows are stored straight from the registers with the epilogue applied.
// Backward-data and the transposed conv run as stride-phase (sub-pixel) sub-convolutions of the
// same engine (no zero insertion, no col2im); two stride-2 width phases are stored interleaved.
// Double and CPUs without AVX2: im2col of a bounded tile of output pixels followed by Eigen's
// GEMM, serial per chunk. Float results therefore differ in rounding between CPUs with and without
// AVX2, never between thread counts.
// Workspace bound (nothing is allocated in proportion to the activations): per thread, an input
// slab of at most 2 MiB — more only when one 32-output-wide tile row needs more, i.e. about
// 4 * (c/groups) * kext_d * (kext_h + stride_h) * (32*stride_w + kext_w) bytes (kext =
// dilation*(kernel-1)+1; for backward-data the roles of c and k swap and strides are 1) — plus a
// 256 KiB output tile and 8 bytes per (input channel, tap) (two tiles and tables where two
// stride-2 width phases are computed side by side); per call, one packed copy of the weights
// (+ 8 bytes per output channel), and for backward-weight 8 partial copies of dw (the fixed
// reduction split). The im2col paths use tiles of 1-2 MB per thread. Buffers are reused across
// calls. Conv3dWorkspaceBytes and friends (below) give the figure for one call.
// Work is split by stereo::ParallelFor into chunks that depend only on the shape (output tiles;
// for backward-weight 8 fixed runs of tiles whose partial sums are added in a fixed order; input-
// channel chunks on the im2col paths), so results are bit-identical for any thread count.
//
// Errors: invalid shapes (non-positive sizes, channels not divisible by groups, empty output,
// output_padding >= stride) throw stereo::InvalidArgument naming the field and value.
// Null data pointers are the caller's bug (only bias/dbias may be null).
#pragma once

#include <cstddef>
#include <string>

namespace stereo::nn::kernels {

// Shape and hyper-parameters of a 2-D convolution (torch.nn.Conv2d).
struct Conv2dShape {
  int n = 1;  // batch size, >= 1
  int c = 1;  // input channels, >= 1, divisible by groups
  int h = 1;  // input height in pixels, >= 1
  int w = 1;  // input width in pixels, >= 1
  int k = 1;  // output channels, >= 1, divisible by groups
  int r = 1;  // kernel height, >= 1
  int s = 1;  // kernel width, >= 1
  int stride_h = 1, stride_w = 1;      // >= 1
  int pad_h = 0, pad_w = 0;            // zero padding on both sides, >= 0
  int dilation_h = 1, dilation_w = 1;  // >= 1
  int groups = 1;                      // >= 1; c/groups inputs feed each of k/groups outputs

  int out_h() const;
  int out_w() const;
  size_t InputSize() const;   // n*c*h*w
  size_t WeightSize() const;  // k*(c/groups)*r*s
  size_t OutputSize() const;  // n*k*out_h*out_w
  // False (and *error says which field and why) for shapes the kernels reject.
  bool IsValid(std::string* error) const;
};

// Shape and hyper-parameters of a 3-D convolution (torch.nn.Conv3d).
struct Conv3dShape {
  int n = 1;  // batch size, >= 1
  int c = 1;  // input channels, >= 1, divisible by groups
  int d = 1;  // input depth (disparity planes for cost volumes), >= 1
  int h = 1;  // input height, >= 1
  int w = 1;  // input width, >= 1
  int k = 1;  // output channels, >= 1, divisible by groups
  int t = 1;  // kernel depth, >= 1
  int r = 1;  // kernel height, >= 1
  int s = 1;  // kernel width, >= 1
  int stride_d = 1, stride_h = 1, stride_w = 1;        // >= 1
  int pad_d = 0, pad_h = 0, pad_w = 0;                 // >= 0
  int dilation_d = 1, dilation_h = 1, dilation_w = 1;  // >= 1
  int groups = 1;                                      // >= 1

  int out_d() const;
  int out_h() const;
  int out_w() const;
  size_t InputSize() const;   // n*c*d*h*w
  size_t WeightSize() const;  // k*(c/groups)*t*r*s
  size_t OutputSize() const;  // n*k*out_d*out_h*out_w
  bool IsValid(std::string* error) const;

  // The 3-D shape of a 2-D convolution (depth 1, kernel depth 1).
  static Conv3dShape From2d(const Conv2dShape& shape);
};

// Shape of a 3-D transposed convolution (torch.nn.ConvTranspose3d). c and d/h/w describe its
// INPUT, k its output channels; the weight is c x k/groups x t x r x s.
struct ConvTranspose3dShape {
  int n = 1;  // batch size, >= 1
  int c = 1;  // input channels, >= 1, divisible by groups
  int d = 1, h = 1, w = 1;  // input depth, height, width, >= 1
  int k = 1;  // output channels, >= 1, divisible by groups
  int t = 1, r = 1, s = 1;  // kernel depth, height, width, >= 1
  int stride_d = 1, stride_h = 1, stride_w = 1;                    // >= 1
  int pad_d = 0, pad_h = 0, pad_w = 0;                             // >= 0
  int output_padding_d = 0, output_padding_h = 0, output_padding_w = 0;  // 0 .. stride-1
  int dilation_d = 1, dilation_h = 1, dilation_w = 1;              // >= 1
  int groups = 1;                                                  // >= 1

  int out_d() const;
  int out_h() const;
  int out_w() const;
  size_t InputSize() const;   // n*c*d*h*w
  size_t WeightSize() const;  // c*(k/groups)*t*r*s
  size_t OutputSize() const;  // n*k*out_d*out_h*out_w
  bool IsValid(std::string* error) const;

  // The convolution whose backward-data pass this transposed convolution is: its input is our
  // output (k channels, out_d x out_h x out_w), its output our input, and the weights coincide.
  Conv3dShape AdjointConv() const;
};

// ---- conv2d (T = float or double) ----
// y = conv(x, w) + bias; bias has k entries or is null.
// Lanes of the widest FMA the float convolution GEMMs run: 16 where ActiveSimd()
// (stereo/base/simd.h: the CPU capped by STEREO_SIMD) is avx512, 8 where it is avx2, 0 for
// scalar (the im2col + Eigen fallbacks). Throws InvalidArgument for an invalid STEREO_SIMD.
// `stereo bench-nn` measures its FMA peak at this width.
int GemmFmaLanes();

template <typename T>
void Conv2dForward(const Conv2dShape& shape, const T* x, const T* w, const T* bias, T* y);
// dx (n x c x h x w) from dy (n x k x out_h x out_w).
template <typename T>
void Conv2dBackwardData(const Conv2dShape& shape, const T* dy, const T* w, T* dx);
// dw (k x c/groups x r x s) and, if non-null, dbias (k) from dy and the forward input x.
template <typename T>
void Conv2dBackwardWeight(const Conv2dShape& shape, const T* dy, const T* x, T* dw, T* dbias);

// ---- conv3d (T = float or double) ----
template <typename T>
void Conv3dForward(const Conv3dShape& shape, const T* x, const T* w, const T* bias, T* y);
template <typename T>
void Conv3dBackwardData(const Conv3dShape& shape, const T* dy, const T* w, T* dx);
template <typename T>
void Conv3dBackwardWeight(const Conv3dShape& shape, const T* dy, const T* x, T* dw, T* dbias);

// ---- conv_transpose3d (T = float or double) ----
// y (n x k x out_d x out_h x out_w) = conv_transpose(x, w) + bias (k entries, nullable).
template <typename T>
void ConvTranspose3dForward(const ConvTranspose3dShape& shape, const T* x, const T* w, const T* bias,
                            T* y);
// dx (n x c x d x h x w) from dy (n x k x out_d x out_h x out_w).
template <typename T>
void ConvTranspose3dBackwardData(const ConvTranspose3dShape& shape, const T* dy, const T* w, T* dx);
// dw (c x k/groups x t x r x s) and, if non-null, dbias (k) from dy and the forward input x.
template <typename T>
void ConvTranspose3dBackwardWeight(const ConvTranspose3dShape& shape, const T* dy, const T* x, T* dw,
                                   T* dbias);

// ---- inference fusion (float only) ----
// y = max(0, scale[k] * conv(x, w) + shift[k]) if relu, else without the max: a convolution
// followed by a batch norm folded into per-channel scale/shift (fold the conv bias into shift:
// shift' = shift + scale * bias). scale and shift have k entries; scale may be null (= 1).
void Conv2dForwardFused(const Conv2dShape& shape, const float* x, const float* w, const float* scale,
                        const float* shift, bool relu, float* y);
void Conv3dForwardFused(const Conv3dShape& shape, const float* x, const float* w, const float* scale,
                        const float* shift, bool relu, float* y);

// ---- workspace (float) ----
// Scratch bytes one float call of `pass` needs with `threads` workers (<= 0: NumThreads()), i.e.
// what the kernels allocate for it on top of x, w and y: on AVX2+FMA CPUs, per taking-part thread
// (at most one per work chunk) the input slab, the output (forward, backward-data) or dy^T
// (backward-weight) tile and the tap offset table, plus per call the packed weights (forward,
// backward-data) or the 8 partial dw copies (backward-weight); on other CPUs the im2col tiles
// (Eigen's own GEMM buffers not counted). Exact for one thread; for more an upper bound (a thread
// that only takes short edge tiles needs less). The per-thread buffers are kept and reused, so a
// process holds the largest of these over its calls. Throws InvalidArgument for invalid shapes.
enum class ConvPass { kForward, kBackwardData, kBackwardWeight };
size_t Conv3dWorkspaceBytes(const Conv3dShape& shape, int threads, ConvPass pass = ConvPass::kForward);
size_t Conv2dWorkspaceBytes(const Conv2dShape& shape, int threads, ConvPass pass = ConvPass::kForward);
// Forward = the backward-data pass of AdjointConv(), and so on.
size_t ConvTranspose3dWorkspaceBytes(const ConvTranspose3dShape& shape, int threads,
                                     ConvPass pass = ConvPass::kForward);

// ---- GEMM (T = float or double) ----
// Row-major BLAS-style: C (m x n) = alpha * op(A) * op(B) + beta * C, op(X) = X or X^T.
// A is m x k (k x m if trans_a) with row stride lda; B is k x n (n x k if trans_b) with row stride
// ldb; C has row stride ldc. beta == 0 means C is not read (it may hold NaN). Parallel over fixed
// blocks of rows of C, so bit-identical for any thread count. Throws InvalidArgument for negative
// sizes or leading dimensions smaller than a row.
template <typename T>
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, T alpha, const T* a, int lda, const T* b,
          int ldb, T beta, T* c, int ldc);

// Floating-point operations of one forward pass (2 per multiply-add, bias not counted); the
// backward-data and backward-weight passes cost the same each. Used by the benchmark.
double Conv2dFlops(const Conv2dShape& shape);
double Conv3dFlops(const Conv3dShape& shape);
double ConvTranspose3dFlops(const ConvTranspose3dShape& shape);

}  // namespace stereo::nn::kernels
