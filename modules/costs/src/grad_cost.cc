// grad: gradient difference on the gray image, optionally mixed with the colour AD.
#include <algorithm>
#include <cmath>
#include <vector>

#include "stereo/support/cost_common.h"
#include "stereo/costs/pixel_costs.h"
#include "stereo/base/parallel.h"

namespace stereo::costs {
namespace {

// Plane 0: horizontal, plane 1: vertical central-difference gradient of the gray image.
std::vector<cv::Mat> Gradients(const Image& image) {
  const cv::Mat gray = image.Gray();
  const int w = gray.cols, h = gray.rows;
  cv::Mat gx(h, w, CV_32FC1), gy(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    const float* row = gray.ptr<float>(y);
    const float* up = gray.ptr<float>(y > 0 ? y - 1 : y);
    const float* down = gray.ptr<float>(y + 1 < h ? y + 1 : y);
    for (int x = 0; x < w; ++x) {
      gx.ptr<float>(y)[x] = 0.5f * (row[x + 1 < w ? x + 1 : x] - row[x > 0 ? x - 1 : x]);
      gy.ptr<float>(y)[x] = 0.5f * (down[x] - up[x]);
    }
  }
  return {gx, gy};
}

}  // namespace

void ComputeGradCost(const Context& context, const Image& left, const Image& right,
                     int min_disparity, int num_disparities, const GradOptions& options,
                     CostVolume* cost) {
  support::CheckPair(left, right, num_disparities, "grad");
  const int width = left.width(), height = left.height(), channels = left.channels();
  support::PrepareVolume(context, width, height, min_disparity, num_disparities, CostType::kF32, "grad", cost);
  const std::vector<cv::Mat> lg = Gradients(left), rg = Gradients(right);
  const bool use_ad = options.ad_weight > 0.0f;
  const std::vector<cv::Mat> lp = use_ad ? support::Planes(left) : std::vector<cv::Mat>();
  // Right planes walked together: 0 = x gradient, 1 = y gradient, 2.. = colour (with AD only).
  std::vector<cv::Mat> rplanes = rg;
  if (use_ad) {
    for (const cv::Mat& plane : support::Planes(right)) rplanes.push_back(plane);
  }
  const float worst = static_cast<float>(cost->WorstValue());
  const float trunc_grad = options.trunc_grad > 0.0f ? options.trunc_grad : worst;
  const float trunc_ad = options.trunc_ad > 0.0f ? options.trunc_ad : worst;
  const float w_ad = options.ad_weight, w_grad = 1.0f - options.ad_weight;
  const float channel_count = static_cast<float>(channels);

  support::ForEachCostCurve(rplanes, min_disparity, worst, cost,
                   [&](int y, int x, float* out, int kb, int ke, const float* r) {
    const float lx = lg[0].ptr<float>(y)[x], ly = lg[1].ptr<float>(y)[x];
    const float* rx = r;
    const float* ry = r + width;
    if (options.vertical) {
      for (int k = kb; k < ke; ++k) {
        out[k] = w_grad * std::min(std::fabs(lx - rx[k]) + std::fabs(ly - ry[k]), trunc_grad);
      }
    } else {
      for (int k = kb; k < ke; ++k) out[k] = w_grad * std::min(std::fabs(lx - rx[k]), trunc_grad);
    }
    if (!use_ad) return;
    const float* colour = r + 2 * static_cast<size_t>(width);
    for (int k = kb; k < ke; ++k) {
      float sum = 0.0f;
      for (int c = 0; c < channels; ++c) {
        sum += std::fabs(lp[c].ptr<float>(y)[x] - colour[static_cast<size_t>(c) * width + k]);
      }
      out[k] += w_ad * std::min(sum / channel_count, trunc_ad);
    }
  });
}

void GradCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeGradCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                  options_, &frame->cost);
}

}  // namespace stereo::costs
