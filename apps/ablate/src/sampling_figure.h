// The paper's Figure 5 for one cell: where a learned self-reassembling refinement (csr, dsr,
// lac_gwcnet with refine=csr|dsr) takes each pixel's neighbours from, drawn over the left image.
#pragma once

#include <opencv2/core.hpp>

#include "stereo/core/image.h"

namespace stereo::ablate::internal {

// `sampling` is StereoFrame::sampling (H x W, CV_32FC(3K): dx, dy, weight per node). Picks four
// pixels, in each quadrant of the image's central part the one whose neighbours reach farthest
// (where the re-assembly does most), and returns an 8-bit BGR picture: the left image
// (at most 400 px wide) with each pixel marked in its own colour and lines to its K sampled
// points, above one 8x-style zoomed inset per pixel in which every sampled point is a disc whose
// area follows its weight. Throws InvalidArgument for a sampling map of another size.
cv::Mat DrawSamplingFigure(const Image& left, const cv::Mat& sampling);

}  // namespace stereo::ablate::internal
