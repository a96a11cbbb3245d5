// bt: Birchfield-Tomasi sampling-insensitive dissimilarity, averaged over colour channels.
#include <algorithm>
#include <cmath>
#include <vector>

#include "cost_common.h"
#include "stereo/census/pixel_costs.h"
#include "stereo/core/parallel.h"

namespace stereo::census {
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
  std::vector<cv::Mat> planes = Planes(image);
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

bool BtOptions::IsValid(std::string* error) const { return CheckTrunc("trunc", trunc, error); }

void ComputeBtCost(const Context& context, const Image& left, const Image& right,
                   int min_disparity, int num_disparities, const BtOptions& options,
                   CostVolume* cost) {
  CheckPair(left, right, num_disparities, "bt");
  const int width = left.width(), channels = left.channels();
  PrepareVolume(context, width, left.height(), min_disparity, num_disparities, CostType::kF32, "bt", cost);
  const std::vector<cv::Mat> lp = BtPlanes(left), rp = BtPlanes(right);
  const float worst = static_cast<float>(cost->WorstValue());
  const float trunc = options.trunc > 0.0f ? options.trunc : worst;
  const float channel_count = static_cast<float>(channels);

  ForEachCostCurve(rp, min_disparity, worst, cost,
                   [&](int y, int x, float* out, int kb, int ke, const float* rrow) {
    for (int k = kb; k < ke; ++k) out[k] = 0.0f;
    for (int c = 0; c < channels; ++c) {
      const float l = lp[c].ptr<float>(y)[x];
      const float l_lo = lp[channels + c].ptr<float>(y)[x];
      const float l_hi = lp[2 * channels + c].ptr<float>(y)[x];
      const float* r = rrow + static_cast<size_t>(c) * width;
      const float* r_lo = rrow + static_cast<size_t>(channels + c) * width;
      const float* r_hi = rrow + static_cast<size_t>(2 * channels + c) * width;
      for (int k = kb; k < ke; ++k) {
        const float d_lr = std::max(0.0f, std::max(l - r_hi[k], r_lo[k] - l));
        const float d_rl = std::max(0.0f, std::max(r[k] - l_hi, l_lo - r[k]));
        out[k] += std::min(d_lr, d_rl);
      }
    }
    for (int k = kb; k < ke; ++k) out[k] = std::min(out[k] / channel_count, trunc);
  });
}

void BtCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeBtCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                options_, &frame->cost);
}

}  // namespace stereo::census
