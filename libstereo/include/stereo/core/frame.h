// StereoFrame: the data that flows through a pipeline. Each stage reads some fields and writes
// others (Stage::inputs / Stage::outputs); the Pipeline checks the order before running.
#pragma once

#include <cstdint>
#include <string>

#include "stereo/core/cost_volume.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/image.h"

namespace stereo {

// Bit flags naming the fields of StereoFrame, for stage input/output declarations.
enum Field : uint32_t {
  kFieldImages = 1u << 0,          // left, right (always present)
  kFieldCost = 1u << 1,            // cost (left-referenced volume)
  kFieldDisparity = 1u << 2,       // disparity (left view)
  kFieldDisparityRight = 1u << 3,  // disparity_right (right view, for LR checks)
  kFieldConfidence = 1u << 4,      // disparity.confidence
  kFieldOutliers = 1u << 5,        // outliers (classified by a left-right check)
};
using FieldSet = uint32_t;

// Values of StereoFrame::outliers.
enum OutlierClass : uint8_t { kConsistent = 0, kOcclusion = 1, kMismatch = 2 };
// "cost", "disparity", ...: comma-separated names of the fields in `fields`.
std::string FieldNames(FieldSet fields);

struct StereoFrame {
  Image left, right;  // same size, same channel count (checked by Pipeline::Run)
  // Disparity search range [min_disparity, max_disparity): max is exclusive, so
  // num_disparities = max - min. min may be negative.
  int min_disparity = 0;
  int max_disparity = 64;

  CostVolume cost;                 // H x W x D, referenced to the left image
  DisparityMap disparity;          // left view
  DisparityMap disparity_right;    // right view (d > 0: right (x, y) matches left (x + d, y))
  // Outlier classes of the left disparity, CV_8UC1, set by a left-right check (Mei et al. 2011):
  // 0 = consistent, 1 = occlusion, 2 = mismatch. Empty until a stage produces it.
  cv::Mat outliers;
  // Where a learned self-reassembling refinement (csr, dsr, lac_gwcnet with refine=csr|dsr)
  // sampled each pixel's K neighbours, filled only when Context::keep_sampling is set (pictures
  // such as the paper's Figure 5 in `stereo ablate --report`; no stage reads it): H x W,
  // CV_32FC(3K), node k in channels 3k..3k+2 = (dx, dy) of the sampled point relative to the
  // pixel, in pixels, and the node's weight (its modulation over the sum of the K modulations).
  cv::Mat sampling;

  int num_disparities() const { return max_disparity - min_disparity; }
};

}  // namespace stereo
