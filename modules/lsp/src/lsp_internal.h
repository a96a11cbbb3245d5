// Private helpers of the LSP cost shared by the descriptor and volume code.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace stereo::lsp::internal {

// Rows per ParallelFor chunk; fixed so the split never depends on the thread count.
constexpr int kRowGrain = 4;

// |f(p)| per pixel (channels summed in order, then sqrt); CV_32FC1.
cv::Mat FeatureNorms(const std::vector<cv::Mat>& features);

// The M descriptor entries of row y: entry m of pixel x goes to out[m * width + x].
void DescriptorRow(const std::vector<cv::Mat>& features, const cv::Mat& norm,
                   const std::vector<int>& dilations, int kernel, float eps2, int y, float* out);

}  // namespace stereo::lsp::internal
