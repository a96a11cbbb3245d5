// Per-region sums for Evaluate (private to src/metrics).
#pragma once

#include <cstddef>
#include <vector>

#include "stereo/core/metrics.h"

namespace stereo::metrics::internal {

// How a pixel enters a region's figures; decided per pixel by the semantics.
enum class PixelRole {
  kScored,          // valid estimate: enters epe/rms/a90/bad/d1
  kBadEverywhere,   // Middlebury invalid: bad in every rate, +INF for a90, not in epe/rms
  kCountedOnly,     // Plain invalid: only in `invalid`
};

class RegionAccumulator {
 public:
  explicit RegionAccumulator(const std::vector<float>* thresholds)
      : thresholds_(thresholds), bad_(thresholds->size(), 0) {}

  // `error` (= |est - gt|) and `gt` are ignored unless role == kScored.
  // `estimated`: the original estimate was valid.
  void Add(float error, float gt, PixelRole role, bool estimated);
  RegionMetrics Finish() const;

 private:
  const std::vector<float>* thresholds_;
  size_t num_pixels_ = 0, num_estimated_ = 0, num_error_ = 0, num_rate_ = 0, d1_ = 0;
  double sum_ = 0.0, sum_sq_ = 0.0;
  std::vector<size_t> bad_;
  std::vector<float> errors_;  // for a90; +INF for kBadEverywhere pixels
};

}  // namespace stereo::metrics::internal
