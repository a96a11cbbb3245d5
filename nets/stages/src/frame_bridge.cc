#include "stereo/nn/stages/frame_bridge.h"

#include <algorithm>
#include <cstring>

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {

Tensor ImageToNetworkInput(const Image& image) {
  static const float kMean[3] = {0.485f, 0.456f, 0.406f};
  static const float kStd[3] = {0.229f, 0.224f, 0.225f};
  const cv::Mat& px = image.pixels;
  if (px.empty() || px.depth() != CV_32F || (px.channels() != 1 && px.channels() != 3)) {
    throw InvalidArgument("network input: expected a canonical gray or colour image (CV_32FC1 / CV_32FC3)");
  }
  const int64_t h = px.rows, w = px.cols, channels = px.channels();
  Tensor out = Tensor::Empty({1, 3, h, w});
  float* p = out.data<float>();
  for (int64_t y = 0; y < h; ++y) {
    const float* row = px.ptr<float>(static_cast<int>(y));
    for (int64_t x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) {
        // BGR storage: RGB channel c is stored at 2 - c; gray uses its one channel.
        const float v = channels == 1 ? row[x] : row[3 * x + (2 - c)];
        p[(c * h + y) * w + x] = (v / 255.0f - kMean[c]) / kStd[c];
      }
    }
  }
  return out;
}

cv::Mat TensorToMat(const Tensor& map) {
  if (map.dtype() != DType::kF32 || map.dim() < 2 || map.numel() != map.size(-1) * map.size(-2)) {
    throw InvalidArgument("TensorToMat: expected a float32 [1 x] H x W tensor, got " + ShapeString(map.shape()) + " " +
                          DTypeName(map.dtype()));
  }
  cv::Mat out(static_cast<int>(map.size(-2)), static_cast<int>(map.size(-1)), CV_32FC1);
  std::memcpy(out.data, map.data<float>(), map.nbytes());
  return out;
}

void WriteDistribution(const Tensor& prob, int64_t top, int64_t left, int window, bool write_cost,
                       StereoFrame* frame) {
  const int width = frame->left.width(), height = frame->left.height();
  if (prob.dtype() != DType::kF32 || prob.dim() != 4 || prob.size(0) != 1 || top < 0 || left < 0 ||
      prob.size(2) < top + height || prob.size(3) < left + width) {
    throw InvalidArgument("WriteDistribution: a 1 x D x H x W float32 distribution covering the " +
                          std::to_string(width) + "x" + std::to_string(height) + " frame is needed, got " +
                          ShapeString(prob.shape()));
  }
  const int64_t d = prob.size(1), plane = prob.size(2) * prob.size(3);
  const float* p = prob.data<float>();
  const Tensor mass = WindowMass(prob, window);  // 1 x H x W, the rule LacGwcNet's slab path uses
  const float* m = mass.data<float>();
  cv::Mat confidence(height, width, CV_32FC1);
  if (write_cost) frame->cost.Reset(width, height, 0, static_cast<int>(d), CostType::kF32, Polarity::kSimilarity);
  for (int y = 0; y < height; ++y) {
    float* row = confidence.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const int64_t at = (top + y) * prob.size(3) + left + x;
      const float* base = p + at;
      row[x] = m[at];
      if (write_cost) {
        float* dst = frame->cost.pixel<float>(y, x);
        for (int64_t k = 0; k < d; ++k) dst[k] = base[k * plane];
      }
    }
  }
  frame->disparity.confidence = confidence;
  if (write_cost) {
    frame->min_disparity = 0;
    frame->max_disparity = static_cast<int>(d);
  }
}

void WriteSampling(const Tensor& offset, const Tensor& modulation, StereoFrame* frame) {
  const int width = frame->left.width(), height = frame->left.height();
  if (offset.dtype() != DType::kF32 || modulation.dtype() != DType::kF32 || offset.dim() != 4 ||
      modulation.dim() != 4 || offset.size(0) != 1 || modulation.size(0) != 1 ||
      offset.size(1) != 2 * modulation.size(1) || offset.size(2) != modulation.size(2) ||
      offset.size(3) != modulation.size(3) || offset.size(2) < height || offset.size(3) < width ||
      3 * modulation.size(1) > CV_CN_MAX) {
    throw InvalidArgument("WriteSampling: offset " + ShapeString(offset.shape()) + " and modulation " +
                          ShapeString(modulation.shape()) + " must be 1 x 2K x H x W and 1 x K x H x W covering the " +
                          std::to_string(width) + "x" + std::to_string(height) + " frame");
  }
  const int nodes = static_cast<int>(modulation.size(1));
  const int64_t hp = offset.size(2), wp = offset.size(3), plane = hp * wp;
  const float* po = offset.data<float>();
  const float* pm = modulation.data<float>();
  // CostReassemble samples p = clamp(q + 1 + delta, 0, size - 1) at u = p * size / (size - 1) - 0.5.
  auto sampled = [](int64_t q, float delta, int64_t size) {
    if (size == 1) return 0.0;
    const double p = std::clamp(static_cast<double>(q) + 1.0 + delta, 0.0, static_cast<double>(size - 1));
    return p * static_cast<double>(size) / static_cast<double>(size - 1) - 0.5;
  };
  frame->sampling.create(height, width, CV_32FC(3 * nodes));
  for (int y = 0; y < height; ++y) {
    float* row = frame->sampling.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const int64_t p = static_cast<int64_t>(y) * wp + x;
      double sum = 1e-8;
      for (int k = 0; k < nodes; ++k) sum += pm[k * plane + p];
      float* out = row + static_cast<size_t>(x) * 3 * nodes;
      for (int k = 0; k < nodes; ++k) {
        out[3 * k] = static_cast<float>(sampled(x, po[(nodes + k) * plane + p], wp) - x);
        out[3 * k + 1] = static_cast<float>(sampled(y, po[k * plane + p], hp) - y);
        out[3 * k + 2] = static_cast<float>(pm[k * plane + p] / sum);
      }
    }
  }
}

}  // namespace stereo::nn
