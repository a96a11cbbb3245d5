// Evaluate(): one pass over the pixels, each known GT pixel added to the accumulators of the
// regions it belongs to. The rules per semantics are documented in metrics.h.
#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "metrics/region_accumulator.h"
#include "stereo/base/error.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

using internal::PixelRole;
using internal::RegionAccumulator;

void CheckMap(const DisparityMap& map, const char* what) {
  if (map.empty() || map.values.type() != CV_32FC1) {
    throw InvalidArgument(std::string("Evaluate: ") + what + " must be a non-empty CV_32FC1 disparity map");
  }
}

void CheckMask(const cv::Mat& mask, const cv::Size& size, const char* what) {
  if (mask.empty()) return;
  if (mask.type() != CV_8UC1) {
    throw InvalidArgument(std::string("Evaluate: ") + what + " must be CV_8UC1, got " +
                          std::to_string(mask.channels()) + " channel(s) of depth " + std::to_string(mask.depth()));
  }
  if (mask.size() != size) {
    throw InvalidArgument(std::string("Evaluate: ") + what + " is " + std::to_string(mask.cols) + "x" +
                          std::to_string(mask.rows) + " but the ground truth is " + std::to_string(size.width) +
                          "x" + std::to_string(size.height));
  }
}

}  // namespace

bool MetricsOptions::IsValid(std::string* error) const {
  for (float t : bad_thresholds) {
    if (!(t > 0.0f) || !std::isfinite(t)) {
      std::ostringstream message;
      message << "bad threshold " << t << " must be a finite number > 0";
      *error = message.str();
      return false;
    }
  }
  if (!(max_disparity >= 0.0f) || !std::isfinite(max_disparity)) {
    std::ostringstream message;
    message << "max_disparity " << max_disparity << " must be finite and >= 0 (0 = no clipping)";
    *error = message.str();
    return false;
  }
  if (!(error_scale > 0.0f) || !std::isfinite(error_scale)) {
    std::ostringstream message;
    message << "error_scale " << error_scale << " must be a finite number > 0 (1 = evaluated pixels)";
    *error = message.str();
    return false;
  }
  return true;
}

SceneMetrics Evaluate(const DisparityMap& estimate, const DisparityMap& ground_truth,
                      const EvaluationMasks& masks, const MetricsOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("Evaluate: " + error);
  CheckMap(estimate, "estimate");
  CheckMap(ground_truth, "ground truth");
  const cv::Size size = ground_truth.values.size();
  if (estimate.values.size() != size) {
    throw InvalidArgument("Evaluate: estimate is " + std::to_string(estimate.width()) + "x" +
                          std::to_string(estimate.height()) + " but the ground truth is " +
                          std::to_string(size.width) + "x" + std::to_string(size.height));
  }
  CheckMask(masks.nonoccluded, size, "nonoccluded mask");
  CheckMask(masks.object_map, size, "object map");
  const bool has_noc_gt = !masks.nonoccluded_ground_truth.empty();
  if (has_noc_gt) {
    CheckMap(masks.nonoccluded_ground_truth, "nonoccluded ground truth");
    if (masks.nonoccluded_ground_truth.values.size() != size) {
      throw InvalidArgument("Evaluate: nonoccluded ground truth is " +
                            std::to_string(masks.nonoccluded_ground_truth.width()) + "x" +
                            std::to_string(masks.nonoccluded_ground_truth.height()) + " but the ground truth is " +
                            std::to_string(size.width) + "x" + std::to_string(size.height));
    }
    if (masks.nonoccluded.empty()) {
      throw InvalidArgument("Evaluate: a nonoccluded ground truth needs the nonoccluded mask");
    }
  }

  const bool has_occ = !masks.nonoccluded.empty();
  const bool has_obj = !masks.object_map.empty();
  const Semantics semantics = options.semantics;
  const bool clip = semantics == Semantics::kMiddlebury && options.max_disparity > 0.0f;
  const bool round = semantics == Semantics::kMiddlebury && options.round_estimates;
  const float scale = options.error_scale;
  const DisparityMap filled = semantics == Semantics::kKitti ? InterpolateBackground(estimate) : DisparityMap();

  enum { kAll, kNoc, kOcc, kFg, kBg, kSparseAll, kSparseNoc, kNumRegions };
  const std::vector<float>* thresholds = &options.bad_thresholds;
  std::vector<RegionAccumulator> acc(kNumRegions, RegionAccumulator(thresholds));

  for (int y = 0; y < size.height; ++y) {
    const float* gt_row = ground_truth.values.ptr<float>(y);
    const float* est_row = estimate.values.ptr<float>(y);
    const float* filled_row = semantics == Semantics::kKitti ? filled.values.ptr<float>(y) : nullptr;
    const uchar* noc_row = has_occ ? masks.nonoccluded.ptr<uchar>(y) : nullptr;
    const uchar* obj_row = has_obj ? masks.object_map.ptr<uchar>(y) : nullptr;
    const float* noc_gt_row = has_noc_gt ? masks.nonoccluded_ground_truth.values.ptr<float>(y) : nullptr;
    for (int x = 0; x < size.width; ++x) {
      const float gt = gt_row[x];
      if (!DisparityMap::IsValid(gt)) continue;
      const bool estimated = DisparityMap::IsValid(est_row[x]);
      float d = est_row[x];
      PixelRole role = PixelRole::kScored;
      if (semantics == Semantics::kKitti) {
        d = filled_row[x];
      } else if (!estimated) {
        role = semantics == Semantics::kMiddlebury ? PixelRole::kBadEverywhere : PixelRole::kCountedOnly;
      } else {
        if (clip) d = std::max(0.0f, std::min(options.max_disparity, d));
        if (round) d = std::round(d);
      }
      // Error and GT in the pixels the figures are given in (D1's relative test is unchanged).
      const float err = scale * std::fabs(d - gt);
      const float gt_scaled = scale * gt;
      acc[kAll].Add(err, gt_scaled, role, estimated);
      if (estimated) acc[kSparseAll].Add(err, gt_scaled, PixelRole::kScored, true);
      if (has_occ) {
        const bool noc = noc_row[x] == 255;
        if (noc && has_noc_gt && DisparityMap::IsValid(noc_gt_row[x])) {
          const float noc_err = scale * std::fabs(d - noc_gt_row[x]);
          const float noc_gt = scale * noc_gt_row[x];
          acc[kNoc].Add(noc_err, noc_gt, role, estimated);
          if (estimated) acc[kSparseNoc].Add(noc_err, noc_gt, PixelRole::kScored, true);
        } else {
          acc[noc ? kNoc : kOcc].Add(err, gt_scaled, role, estimated);
          if (noc && estimated) acc[kSparseNoc].Add(err, gt_scaled, PixelRole::kScored, true);
        }
      }
      if (has_obj) acc[obj_row[x] != 0 ? kFg : kBg].Add(err, gt_scaled, role, estimated);
    }
  }

  SceneMetrics scene;
  scene.bad_thresholds = options.bad_thresholds;
  scene.has_occlusion_mask = has_occ;
  scene.has_object_map = has_obj;
  // Regions that do not apply keep num_pixels = 0, NaN figures, and a bad vector of NaNs.
  scene.all = acc[kAll].Finish();
  scene.sparse_all = acc[kSparseAll].Finish();
  scene.nonoccluded = acc[kNoc].Finish();
  scene.occluded = acc[kOcc].Finish();
  scene.sparse_nonoccluded = acc[kSparseNoc].Finish();
  scene.foreground = acc[kFg].Finish();
  scene.background = acc[kBg].Finish();
  return scene;
}

}  // namespace stereo::metrics
