// Frame <-> tensor conversions at the boundary between the pipeline (cv::Mat, H x W, BGR on the
// 8-bit scale) and the networks (N x C x H x W float32).
#pragma once

#include <opencv2/core.hpp>

#include "stereo/core/frame.h"
#include "stereo/core/image.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {

// The official test preprocessing on a pipeline image: RGB order, value / 255, ImageNet mean /
// std; gray images are replicated to 3 channels. Returns 1 x 3 x H x W float32. For 8-bit
// sources this is bit-identical to torchvision's ToTensor + Normalize on the decoded PNG.
Tensor ImageToNetworkInput(const Image& image);

// A 1 x H x W (or H x W) float tensor as a CV_32FC1 matrix (copied).
cv::Mat TensorToMat(const Tensor& map);

// From a network's final distribution (1 x D x Hp x Wp float32, the frame's pixels at rows
// top..top+H-1 and columns left..left+W-1) writes frame->disparity.confidence: the probability
// mass within +-window bins of each pixel's peak (all bins when window <= 0), clamped to [0, 1];
// and, when write_cost, frame->cost as a D-level similarity volume with disparities 0..D-1.
void WriteDistribution(const Tensor& prob, int64_t top, int64_t left, int window, bool write_cost,
                       StereoFrame* frame);

// From a self-reassembling refinement's offset (1 x 2K x Hp x Wp, rows dy_0..dy_{K-1} then
// dx_*) and modulation (1 x K x Hp x Wp) over a padded copy of the frame (its pixels at the top
// left) writes frame->sampling (StereoFrame): each node's sampled point relative to the pixel,
// by nn::CostReassemble's convention (clamped, scaled to the padded size), and its normalised weight.
void WriteSampling(const Tensor& offset, const Tensor& modulation, StereoFrame* frame);

}  // namespace stereo::nn
