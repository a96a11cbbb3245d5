// The LaC training loss (paper Eqs. 5-7) exactly as the official training code computes it.
//
// Over the valid pixels M = (0 < gt < maxdisp):
//   loss1 = sum_k w_k SL1(pred_k) + w_r SL1(pred_refined)           smooth-L1 (beta 1), mean over M
//   loss2 = sum_k w_k CE(P_k) + w_r CE(P_refined)                    CE = mean over M of
//           -sum_d q(d) log(P(d) + 1e-8),  q = Laplacian around gt, scale b = 2
//   total = mu * loss1 + loss2      (unimodal constraint on; mu = 0.1)
//   total = loss1                   (unimodal constraint off: smooth-L1 only)
// with head weights w = 0.5, 0.7, 1.0 and w_r = 1.0. The refined terms exist when the model has a
// refinement (the CE term only for CSR, which has a refined distribution).
#pragma once

#include <string>
#include <vector>

#include "stereo/nn/models/lac_gwcnet.h"

namespace stereo::nn::models {

struct LacLossOptions {
  std::vector<double> head_weights{0.5, 0.7, 1.0};  // one per hourglass head, >= 0
  double refined_weight = 1.0;                      // >= 0
  double mu = 0.1;                                  // smooth-L1 factor with the unimodal constraint
  double laplace_scale = 2.0;                       // b of the Laplacian target distribution, > 0
  bool IsValid(std::string* error) const;
};

struct LacLoss {
  std::vector<Tensor> smooth_l1;      // per head, then the refined one if any (shape [])
  std::vector<Tensor> cross_entropy;  // per head, then the refined one (CSR) — empty without unimodal
  Tensor loss1, loss2;                // the weighted sums (loss2 undefined without unimodal)
  Tensor total;                       // what Backward starts from
};

// `out` from a training-mode LacGwcNet::Run (three heads); gt: N x H x W in pixels.
LacLoss ComputeLacLoss(const LacGwcNetOutput& out, const Tensor& gt, const LacGwcNetOptions& model,
                       const LacLossOptions& options = {});

}  // namespace stereo::nn::models
