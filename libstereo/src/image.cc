#include "stereo/core/image.h"

#include <opencv2/imgproc.hpp>

#include "stereo/base/error.h"

namespace stereo {

cv::Mat Image::Gray() const {
  if (pixels.channels() == 1) return pixels;
  cv::Mat gray(pixels.rows, pixels.cols, CV_32FC1);
  ColourToGray(pixels, gray);
  return gray;
}

void Image::ColourToGray(const cv::Mat& colour, cv::Mat gray) {
  // `gray` is a header sharing the caller's data: it must already have the output's shape, or
  // cvtColor would write into a fresh buffer the caller never sees.
  if (gray.rows != colour.rows || gray.cols != colour.cols || gray.type() != CV_32FC1) {
    throw InvalidArgument("Image::ColourToGray: the output must be CV_32FC1 of the input's size");
  }
  cv::cvtColor(colour, gray, cv::COLOR_BGR2GRAY);
}

cv::Mat Image::ToU8() const {
  cv::Mat out;
  pixels.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

Image Image::FromMat(const cv::Mat& mat, const std::string& what) {
  if (mat.empty()) throw InvalidArgument(what + ": empty image");
  const int channels = mat.channels();
  if (channels != 1 && channels != 3 && channels != 4) {
    throw InvalidArgument(what + ": expected 1, 3 or 4 channels, got " + std::to_string(channels));
  }
  Image image;
  double scale = 1.0;
  switch (mat.depth()) {
    case CV_8U: image.source_bit_depth = 8; break;
    case CV_16U: image.source_bit_depth = 16; scale = 1.0 / 257.0; break;
    case CV_32F: image.source_bit_depth = 8; break;  // assumed already on the 8-bit scale
    default:
      throw InvalidArgument(what + ": unsupported pixel depth (expected 8-bit, 16-bit or float)");
  }
  cv::Mat src = mat;
  if (channels == 4) cv::cvtColor(mat, src, cv::COLOR_BGRA2BGR);
  src.convertTo(image.pixels, CV_MAKETYPE(CV_32F, src.channels()), scale);
  if (mat.depth() == CV_32F && cv::checkRange(image.pixels, true) == false) {
    throw InvalidArgument(what + ": image contains NaN or infinite values");
  }
  return image;
}

}  // namespace stereo
