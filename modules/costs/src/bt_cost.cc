// bt: Birchfield-Tomasi sampling-insensitive dissimilarity, averaged over colour channels.
#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <vector>

#include "stereo/support/cost_common.h"
#include "stereo/costs/pixel_costs.h"
#include "stereo/base/parallel.h"

namespace stereo::costs {
namespace {

constexpr int kMaxChannels = 3;  // CheckPair admits 1 or 3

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
  const float channel_count = static_cast<float>(channels);

  support::ForEachCostCurve(rp, min_disparity, worst, cost,
                   [&](int y, int x, float* out, int kb, int ke, const float* rrow) {
    float l[kMaxChannels], l_lo[kMaxChannels], l_hi[kMaxChannels];
    const float* r[kMaxChannels];
    const float* r_lo[kMaxChannels];
    const float* r_hi[kMaxChannels];
    for (int c = 0; c < channels; ++c) {
      l[c] = lp[c].ptr<float>(y)[x];
      l_lo[c] = lp[channels + c].ptr<float>(y)[x];
      l_hi[c] = lp[2 * channels + c].ptr<float>(y)[x];
      r[c] = rrow + static_cast<size_t>(c) * width;
      r_lo[c] = rrow + static_cast<size_t>(channels + c) * width;
      r_hi[c] = rrow + static_cast<size_t>(2 * channels + c) * width;
    }
    int k = kb;
#if defined(__AVX2__)
    // Eight disparities at a time, each lane computing exactly the scalar expression below:
    // std::max(a, b) is _mm256_max_ps(b, a) and std::min(a, b) is _mm256_min_ps(b, a), also for
    // equal or signed-zero operands, and the channel sum starts at 0 and adds in channel order.
    const __m256 zero = _mm256_setzero_ps(), count = _mm256_set1_ps(channel_count);
    const __m256 limit = _mm256_set1_ps(trunc);
    for (; k + 8 <= ke; k += 8) {
      __m256 sum = zero;
      for (int c = 0; c < channels; ++c) {
        const __m256 lv = _mm256_set1_ps(l[c]);
        const __m256 rv = _mm256_loadu_ps(r[c] + k);
        const __m256 d_lr = _mm256_max_ps(
            _mm256_max_ps(_mm256_sub_ps(_mm256_loadu_ps(r_lo[c] + k), lv),
                          _mm256_sub_ps(lv, _mm256_loadu_ps(r_hi[c] + k))),
            zero);
        const __m256 d_rl = _mm256_max_ps(
            _mm256_max_ps(_mm256_sub_ps(_mm256_set1_ps(l_lo[c]), rv),
                          _mm256_sub_ps(rv, _mm256_set1_ps(l_hi[c]))),
            zero);
        sum = _mm256_add_ps(sum, _mm256_min_ps(d_rl, d_lr));
      }
      _mm256_storeu_ps(out + k, _mm256_min_ps(limit, _mm256_div_ps(sum, count)));
    }
#endif
    for (; k < ke; ++k) {
      float sum = 0.0f;
      for (int c = 0; c < channels; ++c) {
        const float d_lr = std::max(0.0f, std::max(l[c] - r_hi[c][k], r_lo[c][k] - l[c]));
        const float d_rl = std::max(0.0f, std::max(r[c][k] - l_hi[c], l_lo[c] - r[c][k]));
        sum += std::min(d_lr, d_rl);
      }
      out[k] = std::min(sum / channel_count, trunc);
    }
  });
}

void BtCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeBtCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                options_, &frame->cost);
}

}  // namespace stereo::costs
