// The patch objective of the learned_cost descriptor network (MC-CNN's hinge, on whole crops):
// every pixel with usable ground truth is a training example of one positive and two negative
// matches, read off the cosine similarity volume S = CosineVolume(desc_L, desc_R, D):
//   positive  s+ = (1 - a) S(floor(g)) + a S(floor(g) + 1)      (g = gt disparity, a = g - floor(g))
//   hard      s_h = max S(k) over k with |k - g| >= 2, k <= x   (the strongest wrong match)
//   random    s_r = S(round(g +- u)), u uniform in [2, 8], sign random (MC-CNN's negative)
//   loss      mean over examples of [max(0, m + s_h - s+) + max(0, m + s_r - s+)] / 2
// A pixel is an example when 0 < g < D - 1 and x - floor(g) - 1 >= 0 (both positive bins lie in
// the right image) and a hard negative exists. The random draws hash (sample, y, x, g), so the
// loss is a pure function of its inputs.
#pragma once

#include <cstdint>

#include "stereo/nn/tensor.h"

namespace stereo::nn::models {

struct PatchHingeLoss {
  Tensor total;              // scalar, differentiable in the similarity volume
  double hard = 0.0;         // mean hinge on the hard negatives (for the log)
  double random = 0.0;       // mean hinge on the random negatives
  int64_t examples = 0;      // pixels used
};

// similarity: N x D x H x W (CosineVolume), gt: N x H x W float (<= 0 unknown), margin >= 0.
PatchHingeLoss ComputePatchHingeLoss(const Tensor& similarity, const Tensor& gt, double margin);

// Winner-takes-all on a similarity volume, only over k <= x (in the right image): N x H x W
// float disparities. Not differentiable.
Tensor SimilarityWta(const Tensor& similarity);

}  // namespace stereo::nn::models
