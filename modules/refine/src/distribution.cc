#include "stereo/refine/distribution.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

CostVolume ToLogits(const CostVolume& cost, float temperature) {
  if (cost.empty()) throw InvalidArgument("to_logits: the frame has no cost volume");
  CostVolume out(cost.width(), cost.height(), cost.min_disparity(), cost.num_disparities(), CostType::kF32,
                 Polarity::kSimilarity);
  const double scale = (cost.polarity() == Polarity::kCost ? -1.0 : 1.0) / temperature;
  const int d = cost.num_disparities();
  ParallelFor(0, cost.height(), 1, [&](int b, int e) {
    for (int y = b; y < e; ++y) {
      for (int x = 0; x < cost.width(); ++x) {
        float* dst = out.pixel<float>(y, x);
        for (int k = 0; k < d; ++k) dst[k] = static_cast<float>(cost.Get(y, x, k) * scale);
      }
    }
  });
  return out;
}

DisparityMap RegressDistribution(const CostVolume& logits, int window) {
  if (logits.empty()) throw InvalidArgument("regress: the frame has no cost volume");
  if (logits.type() != CostType::kF32 || logits.polarity() != Polarity::kSimilarity) {
    throw InvalidArgument(std::string("regress: expected a float32 logits volume (run to_logits first), got ") +
                          CostTypeName(logits.type()) +
                          (logits.polarity() == Polarity::kCost ? " costs" : " similarities"));
  }
  const int w = logits.width(), h = logits.height(), d = logits.num_disparities();
  DisparityMap out(w, h);
  out.confidence = cv::Mat(h, w, CV_32FC1);
  ParallelFor(0, h, 1, [&](int b, int e) {
    std::vector<double> p(static_cast<size_t>(d));
    for (int y = b; y < e; ++y) {
      for (int x = 0; x < w; ++x) {
        const float* l = logits.pixel<float>(y, x);
        const float peak = *std::max_element(l, l + d);
        if (!std::isfinite(peak)) {
          out.at(y, x) = DisparityMap::kInvalid;
          out.confidence.at<float>(y, x) = 0.0f;
          continue;
        }
        double sum = 0;
        for (int k = 0; k < d; ++k) sum += p[k] = std::exp(static_cast<double>(l[k]) - peak);
        for (auto& v : p) v /= sum;
        double value = 0, mass = 1;
        if (window == 0) {
          for (int k = 0; k < d; ++k) value += p[k] * k;
        } else {
          const int arg = static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
          double s = 0;
          for (int k = -window; k <= window; ++k) s += p[std::clamp(arg + k, 0, d - 1)];
          s += 1e-8;
          for (int k = -window; k <= window; ++k) {
            const int i = std::clamp(arg + k, 0, d - 1);
            value += p[i] / s * i;
          }
          mass = 0;
          for (int i = std::max(0, arg - window); i <= std::min(d - 1, arg + window); ++i) mass += p[i];
        }
        out.at(y, x) = static_cast<float>(logits.min_disparity() + value);
        out.confidence.at<float>(y, x) = static_cast<float>(std::min(mass, 1.0));
      }
    }
  });
  return out;
}

void ToLogitsStage::Run(const Context& context, StereoFrame* frame) const {
  CheckMemoryBudget(context, frame->cost.num_elements() * sizeof(float), "to_logits float32 logits volume");
  frame->cost = ToLogits(frame->cost, options_.temperature);
}

void RegressStage::Run(const Context&, StereoFrame* frame) const {
  frame->disparity = RegressDistribution(frame->cost, options_.window);
}

}  // namespace stereo::refine
