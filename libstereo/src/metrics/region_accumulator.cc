#include "metrics/region_accumulator.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace stereo::metrics::internal {
namespace {

// KITTI devkit thresholds: ABS_THRESH = 3 px, REL_THRESH = 5%, compared in float.
constexpr float kD1Absolute = 3.0f;
constexpr float kD1Relative = 0.05f;

double Percent(size_t count, size_t total) {
  return total == 0 ? RegionMetrics::kNaN : 100.0 * static_cast<double>(count) / static_cast<double>(total);
}

}  // namespace

void RegionAccumulator::Add(float error, float gt, PixelRole role, bool estimated) {
  ++num_pixels_;
  num_estimated_ += estimated ? 1 : 0;
  switch (role) {
    case PixelRole::kScored: {
      ++num_error_;
      ++num_rate_;
      sum_ += error;
      sum_sq_ += static_cast<double>(error) * error;
      for (size_t k = 0; k < bad_.size(); ++k) bad_[k] += error > (*thresholds_)[k] ? 1 : 0;
      // Devkit: err > 3 && err / |gt| > 0.05, in float (gt = 0 gives +INF: relative test passes).
      d1_ += (error > kD1Absolute && error / std::fabs(gt) > kD1Relative) ? 1 : 0;
      errors_.push_back(error);
      return;
    }
    case PixelRole::kBadEverywhere: {
      ++num_rate_;
      ++d1_;
      for (size_t& bad : bad_) ++bad;
      errors_.push_back(std::numeric_limits<float>::infinity());
      return;
    }
    case PixelRole::kCountedOnly:
      return;
  }
}

RegionMetrics RegionAccumulator::Finish() const {
  RegionMetrics m;
  m.num_pixels = num_pixels_;
  m.num_estimated = num_estimated_;
  m.num_error_pixels = num_error_;
  m.num_rate_pixels = num_rate_;
  if (num_error_ > 0) {
    m.epe = sum_ / static_cast<double>(num_error_);
    m.rms = std::sqrt(sum_sq_ / static_cast<double>(num_error_));
  }
  m.bad.resize(bad_.size());
  for (size_t k = 0; k < bad_.size(); ++k) m.bad[k] = Percent(bad_[k], num_rate_);
  m.d1 = Percent(d1_, num_rate_);
  m.invalid = Percent(num_pixels_ - num_estimated_, num_pixels_);
  m.density = Percent(num_estimated_, num_pixels_);
  if (!errors_.empty()) {
    // k = ceil(0.9 n) in integers; the k-th smallest (1-based) error.
    const size_t n = errors_.size();
    const size_t k = (9 * n + 9) / 10;
    std::vector<float> sorted = errors_;
    std::nth_element(sorted.begin(), sorted.begin() + (k - 1), sorted.end());
    m.a90 = sorted[k - 1];
  }
  return m;
}

}  // namespace stereo::metrics::internal
