// Guided aggregation ops of GA-Net (Zhang et al., CVPR 2019): semi-global (SGA) and local (LGA)
// guided aggregation, with their backward rules next to the forward (nets/src/ops_guided.cc), and
// the L1 normalisation that turns raw guidance into aggregation weights.
//
// The semantics follow the official CUDA kernels (feihuzhang/GANet@0d9d94f, libs/GANet/src/
// GANet_kernel.cu), as specified in ../shared/ganet_reference.md sections 2-4:
//
// SGA, for each of four scan directions r (down, up, right, left) and every (n, c) separately:
//   A_r(p, d) = w0 C(p,d) + w1 A_r(q,d) + w2 A_r(q,d-1) + w3 A_r(q,d+1) + w4 max_d' A_r(q,d')
// where q is the previous pixel of p along r, the weights w0..w4 are taken at p, an out-of-range
// disparity (d-1 < 0 or d+1 >= D) reads C(p, d) instead, and the first pixel of each scan line has
// no q: A_r(p, d) = (w0 + w1 + w2 + w3 + w4) C(p, d) (summed term by term, as the kernel does).
// out = element-wise max over the four directions (ties go to the earlier direction).
//
// LGA (one pass): out(n,d,y,x) = sum over (dd, i, j) in [-1,1] x [-2,2] x [-2,2] of
//   F[n, 25(dd+1) + 5(i+2) + (j+2), y, x] * X~,   X~ = X(n, d+dd, y+i, x+j) when all three
// indices are in range and X(n, d, y, x) (the centre value) otherwise.
//
// Both are linear in the cost for fixed weights (SGA piecewise, through the max terms). Results
// are bit-identical for any thread count (fixed per-(n, c) / per-row jobs).
#pragma once

#include <string>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

// Which backward rule Sga records.
enum class SgaBackward {
  // The exact derivative of the forward above, including the first pixel of every scan line.
  kExact,
  // The official CUDA rule: on the first pixel of each scan line (row 0 for down, row H-1 for up,
  // column 0 for right, column W-1 for left) it drops the w1..w4 terms of dC (keeping the
  // [d = 0] w2 and [d = D-1] w3 ones) and gives dw1..dw4 = 0. Use it to reproduce official
  // training; elsewhere the two rules agree.
  kOfficial,
};

struct SgaOptions {
  SgaBackward backward = SgaBackward::kExact;  // see SgaBackward
  bool IsValid(std::string* error) const;
};

// x: N x C x D x H x W cost (F32 or F64). weights: N x 20C x H x W in the official layout
// [direction (down, up, right, left)][channel c][k = 0..4], i.e. channel r*5C + 5c + k holds w_k
// of direction r for volume channel c; GA-Net L1-normalises each group of five (L1Normalize over
// a reshape to N x 4C x 5 x HW) but Sga accepts any weights. Returns N x C x D x H x W.
// Differentiable in both inputs.
Tensor Sga(const Tensor& x, const Tensor& weights, const SgaOptions& options = {});

// x: N x D x H x W (the disparity axis in the channel slot), filters: N x 75 x H x W, the 75
// weights of each output pixel shared by all d. One LGA pass; GA-Net applies it twice with the
// same filters (its "LGA2"). Differentiable in both inputs (exact).
Tensor Lga(const Tensor& x, const Tensor& filters);

// x / max(sum over dim of |x|, eps), as torch.nn.functional.normalize(x, p=1, dim). The derivative
// of |x| at 0 is taken as 0.
Tensor L1Normalize(const Tensor& x, int dim, double eps = 1e-12);

}  // namespace stereo::nn
