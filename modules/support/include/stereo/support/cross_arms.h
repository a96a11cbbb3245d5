// Cross-shaped adaptive support regions (Zhang et al. 2009, with the rules of Mei et al. 2011).
//
// Every pixel p gets four arms (left, right, up, down). An arm grows from p one pixel at a time and
// stops before the first pixel q that violates any of (Dc = max channel |difference|, 8-bit scale):
//   1. Dc(p, q) < tau1 and Dc(q, q_prev) < tau1   (q_prev: q's neighbour one step back towards p)
//   2. |p - q| <= l1                              (maximum arm length)
//   3. Dc(p, q) < tau2 when |p - q| > l2          (stricter colour limit for long arms)
// or would leave the image. Arm lengths count pixels beyond p (0 = the arm is p alone).
// Used by the `cbca` aggregation stage and by region voting (refinement), hence a library of its
// own below both (stereo::support).
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/image.h"

namespace stereo::support {

struct CrossArmOptions {
  int l1 = 34;         // maximum arm length in pixels, 1..1000
  int l2 = 17;         // arm length beyond which the stricter threshold tau2 applies, 0..l1
  float tau1 = 20.0f;  // colour threshold (max channel difference, 8-bit scale) for arms up to l2, > 0
  float tau2 = 6.0f;   // colour threshold beyond l2, > 0 (normally < tau1)
  bool IsValid(std::string* error) const;
};

// Arm lengths, each CV_16SC1 of the image's size H x W, values in [0, l1].
struct CrossArms {
  cv::Mat left, right, up, down;
};

// Throws InvalidArgument for invalid options or an empty image. Works on gray or colour images.
CrossArms ComputeCrossArms(const Image& image, const CrossArmOptions& options);
// The same into *arms, reusing its matrices when they have the image's size (a caller that keeps
// them between frames then touches no fresh pages). Identical results.
void ComputeCrossArms(const Image& image, const CrossArmOptions& options, CrossArms* arms);

}  // namespace stereo::support
