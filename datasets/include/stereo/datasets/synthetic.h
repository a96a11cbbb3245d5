// Deterministic synthetic stereo pairs with exact ground truth, for tests.
//
// The scene is a textured background plane plus a few fronto-parallel or slanted rectangles in
// front of it. The right image is rendered from the same scene (not by warping the left one), so
// occlusions are real: left pixels whose match is hidden in the right view are marked occluded.
// Same options and seed -> bit-identical images.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/disparity_map.h"
#include "stereo/core/image.h"

namespace stereo::datasets {

struct SyntheticOptions {
  int width = 131;            // pixels, >= 16
  int height = 97;            // pixels, >= 16
  int channels = 1;           // 1 (gray) or 3 (colour)
  int bit_depth = 8;          // 8 or 16: depth of the rendered matrices before Image conversion
  float background_disparity = 4.0f;   // disparity of the background plane at its centre, >= 0
  float background_slant = 0.0f;       // disparity change per pixel along x for the background,
                                       // [-0.5, 0.5]; ignored when integer_disparities
  int num_objects = 3;        // foreground rectangles, 0..16
  float max_disparity = 20.0f;         // foreground disparities lie in (background, max_disparity]
  bool integer_disparities = true;     // true: every surface fronto-parallel at an integer
                                       // disparity (exact integer GT, slants dropped);
                                       // false: real-valued disparities, slanted surfaces
  float noise_sigma = 0.0f;   // Gaussian noise added to both images, in 8-bit units
  uint64_t seed = 1;          // any value; same seed and options -> bit-identical pair
  bool IsValid(std::string* error) const;
};

struct SyntheticPair {
  Image left, right;
  DisparityMap ground_truth;        // left view, every pixel valid
  DisparityMap ground_truth_right;  // right view
  cv::Mat nonoccluded;              // CV_8UC1, 255 = visible in both views, 0 = occluded in right
  int max_disparity = 0;            // ceil(max GT) + 1: a sufficient search range [0, max)
};

// Throws InvalidArgument when options are invalid.
SyntheticPair MakeSyntheticPair(const SyntheticOptions& options);

}  // namespace stereo::datasets
