// ad: mean absolute colour difference, optionally truncated.
#include <cmath>
#include <vector>

#include "stereo/support/cost_common.h"
#include "stereo/costs/pixel_costs.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::costs {


void ComputeAdCost(const Context& context, const Image& left, const Image& right,
                   int min_disparity, int num_disparities, const AdOptions& options,
                   CostVolume* cost) {
  support::CheckPair(left, right, num_disparities, "ad");
  const int width = left.width(), channels = left.channels();
  support::PrepareVolume(context, width, left.height(), min_disparity, num_disparities, CostType::kF32, "ad", cost);
  const std::vector<cv::Mat> lp = support::Planes(left), rp = support::Planes(right);
  const float worst = static_cast<float>(cost->WorstValue());
  const float trunc = options.trunc > 0.0f ? options.trunc : worst;
  const float channel_count = static_cast<float>(channels);

  support::ForEachCostCurve(rp, min_disparity, worst, cost,
                   [&](int y, int x, float* out, int kb, int ke, const float* r0) {
    if (channels == 1) {
      const float l = lp[0].ptr<float>(y)[x];
      for (int k = kb; k < ke; ++k) out[k] = std::min(std::fabs(l - r0[k]), trunc);
      return;
    }
    const float l0 = lp[0].ptr<float>(y)[x], l1 = lp[1].ptr<float>(y)[x], l2 = lp[2].ptr<float>(y)[x];
    const float* r1 = r0 + width;
    const float* r2 = r1 + width;
    for (int k = kb; k < ke; ++k) {
      const float sum = std::fabs(l0 - r0[k]) + std::fabs(l1 - r1[k]) + std::fabs(l2 - r2[k]);
      out[k] = std::min(sum / channel_count, trunc);
    }
  });
}

void AdCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeAdCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                options_, &frame->cost);
}

}  // namespace stereo::costs
