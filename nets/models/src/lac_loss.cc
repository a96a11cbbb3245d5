#include "stereo/nn/models/lac_loss.h"

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {

bool LacLossOptions::IsValid(std::string* error) const {
  std::string e;
  for (double w : head_weights) if (!(w >= 0.0)) e = "head weights must be >= 0";
  if (head_weights.size() != 3) e = "three head weights are needed (one per hourglass)";
  if (!(refined_weight >= 0.0) || !(mu >= 0.0)) e = "refined_weight and mu must be >= 0";
  if (!(laplace_scale > 0.0)) e = "laplace_scale must be > 0";
  if (!e.empty() && error != nullptr) *error = e;
  return e.empty();
}

LacLoss ComputeLacLoss(const LacGwcNetOutput& out, const Tensor& gt, const LacGwcNetOptions& model,
                       const LacLossOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("LacLoss: " + error);
  if (out.disparities.size() != 3) {
    throw InvalidArgument("LacLoss: expected the three heads of a training-mode forward, got " +
                          std::to_string(out.disparities.size()));
  }
  if (gt.shape() != out.disparities[0].shape()) {
    throw InvalidArgument("LacLoss: ground truth " + ShapeString(gt.shape()) + " vs prediction " +
                          ShapeString(out.disparities[0].shape()));
  }
  // M = (gt > 0) & (gt < maxdisp), as a float mask.
  Tensor mask = Tensor::Empty(gt.shape(), gt.dtype());
  {
    std::vector<double> g = gt.ToDoubleVector();
    for (auto& v : g) v = (v > 0.0 && v < model.max_disparity) ? 1.0 : 0.0;
    mask = Tensor::FromVector(g, gt.shape()).To(gt.dtype());
  }
  LacLoss loss;
  auto weighted = [](Tensor acc, const Tensor& term, double w) {
    Tensor t = MulScalar(term, w);
    return acc.defined() ? Add(acc, t) : t;
  };
  for (int k = 0; k < 3; ++k) {
    loss.smooth_l1.push_back(MaskedSmoothL1(out.disparities[k], gt, mask));
    loss.loss1 = weighted(loss.loss1, loss.smooth_l1.back(), options.head_weights[k]);
  }
  if (out.refined.defined()) {
    loss.smooth_l1.push_back(MaskedSmoothL1(out.refined, gt, mask));
    loss.loss1 = weighted(loss.loss1, loss.smooth_l1.back(), options.refined_weight);
  }
  if (!model.unimodal) {
    loss.total = loss.loss1;
    return loss;
  }
  auto ce = [&](const Tensor& prob) {
    return LaplacianCrossEntropy(LogShifted(prob, 1e-8), gt, mask, options.laplace_scale);
  };
  for (int k = 0; k < 3; ++k) {
    loss.cross_entropy.push_back(ce(out.probabilities[k]));
    loss.loss2 = weighted(loss.loss2, loss.cross_entropy.back(), options.head_weights[k]);
  }
  if (out.refined_probability.defined()) {
    loss.cross_entropy.push_back(ce(out.refined_probability));
    loss.loss2 = weighted(loss.loss2, loss.cross_entropy.back(), options.refined_weight);
  }
  loss.total = Add(MulScalar(loss.loss1, options.mu), loss.loss2);
  return loss;
}

}  // namespace stereo::nn::models
