// A uniformly random 8-bit colour image for the learned stages' tests (the networks need three
// channels; the values only have to be reproducible from the seed).
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

#include "stereo/core/image.h"

namespace stereo::testing {

inline Image RandomRgbImage(int w, int h, uint64_t seed) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  return Image::FromMat(m, "test image");
}

}  // namespace stereo::testing
