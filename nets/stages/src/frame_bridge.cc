#include "stereo/nn/stages/frame_bridge.h"

#include <cstring>

#include "stereo/base/error.h"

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

}  // namespace stereo::nn
