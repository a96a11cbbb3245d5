// bt: Birchfield-Tomasi sampling-insensitive dissimilarity, averaged over colour channels.
#include <algorithm>
#include <cmath>
#include <vector>

#include "bt_row.h"
#include "stereo/core/simd.h"
#include "stereo/support/cost_common.h"
#include "stereo/costs/pixel_costs.h"
#include "stereo/base/parallel.h"

namespace stereo::costs {
namespace {

// Minimum / maximum of I(x) and the half-way values to its neighbours, for every pixel of a row.
void HalfSampleRange(const float* row, int width, float* lo, float* hi) {
  for (int x = 0; x < width; ++x) {
    const float c = row[x];
    const float minus = 0.5f * (c + row[x > 0 ? x - 1 : x]);
    const float plus = 0.5f * (c + row[x + 1 < width ? x + 1 : x]);
    lo[x] = std::min(c, std::min(minus, plus));
    hi[x] = std::max(c, std::max(minus, plus));
  }
}

// Planes 0..C-1: intensity, C..2C-1: lower bound, 2C..3C-1: upper bound of one row.
std::vector<cv::Mat> BtPlanes(const Image& image) {
  std::vector<cv::Mat> planes = support::Planes(image);
  const int channels = static_cast<int>(planes.size());
  for (int c = 0; c < channels; ++c) planes.push_back(cv::Mat(planes[c].size(), CV_32FC1));
  for (int c = 0; c < channels; ++c) planes.push_back(cv::Mat(planes[c].size(), CV_32FC1));
  for (int c = 0; c < channels; ++c) {
    for (int y = 0; y < image.height(); ++y) {
      HalfSampleRange(planes[c].ptr<float>(y), image.width(), planes[channels + c].ptr<float>(y),
                      planes[2 * channels + c].ptr<float>(y));
    }
  }
  return planes;
}

}  // namespace


void ComputeBtCost(const Context& context, const Image& left, const Image& right,
                   int min_disparity, int num_disparities, const BtOptions& options,
                   CostVolume* cost) {
  support::CheckPair(left, right, num_disparities, "bt");
  const int width = left.width(), channels = left.channels();
  support::PrepareVolume(context, width, left.height(), min_disparity, num_disparities, CostType::kF32, "bt", cost);
  const std::vector<cv::Mat> lp = BtPlanes(left), rp = BtPlanes(right);
  const float worst = static_cast<float>(cost->WorstValue());
  const float trunc = options.trunc > 0.0f ? options.trunc : worst;

  const bool avx2 = ActiveSimd() >= SimdLevel::kAvx2;
  bt_internal::BtRowInput shape;
  shape.width = width;
  shape.channels = channels;
  shape.min_disparity = min_disparity;
  shape.num_disparities = num_disparities;
  shape.worst = worst;
  shape.trunc = trunc;
  // The row kernel is chosen once, at run time.
  support::ForEachCostRow(rp, left.height(), [&](int y, const float* rrev) {
    bt_internal::BtRowInput in = shape;
    in.rrev = rrev;
    for (int p = 0; p < 3 * channels; ++p) in.left[p] = lp[p].ptr<float>(y);
    float* out_row = cost->pixel<float>(y, 0);
    if (!(avx2 && bt_internal::BtRowAvx2(in, out_row))) bt_internal::BtRowScalar(in, out_row);
  });
}

void BtCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeBtCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                options_, &frame->cost);
}

}  // namespace stereo::costs
