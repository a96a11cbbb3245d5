// Images as every stage sees them.
//
// Inputs come in many kinds (8/16-bit, gray/colour/RGBA, palette PNG). They are converted once,
// at the boundary (Image::FromMat or io::ReadImage), to one canonical form:
//   * float32, 1 channel (gray) or 3 channels (BGR, OpenCV's order);
//   * intensities on the 8-bit scale [0, 255]: 16-bit sources are divided by 257, so every
//     threshold tuned for 8-bit images (AD-Census lambdas, CBCA tau) applies unchanged.
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace stereo {

struct Image {
  cv::Mat pixels;            // CV_32FC1 or CV_32FC3, canonical form described above.
  int source_bit_depth = 8;  // 8 or 16: the depth of the file or matrix it came from.

  int width() const { return pixels.cols; }
  int height() const { return pixels.rows; }
  int channels() const { return pixels.channels(); }
  bool empty() const { return pixels.empty(); }

  // Gray version (CV_32FC1, same scale); shares data when already gray.
  cv::Mat Gray() const;
  // The conversion Gray() applies to colour pixels, for callers that convert rows as they need
  // them: `colour` (CV_32FC3) into `gray`, a CV_32FC1 matrix (or row range) of the same size.
  static void ColourToGray(const cv::Mat& colour, cv::Mat gray);
  // 8-bit version (CV_8UC1 or CV_8UC3), rounded and saturated; for peers such as cv::StereoSGBM.
  cv::Mat ToU8() const;

  // Converts any CV_8U/CV_16U/CV_32F matrix with 1, 3 or 4 channels (alpha dropped).
  // `what` names the source in error messages (a path, "left image", ...).
  static Image FromMat(const cv::Mat& mat, const std::string& what);
};

}  // namespace stereo
