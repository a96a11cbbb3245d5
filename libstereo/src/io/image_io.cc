// Image files through OpenCV's codecs, with the toolkit's error contract: cv::imread returns an
// empty matrix for both "missing" and "corrupt", so existence and permissions are checked first
// and an empty result afterwards means the content could not be decoded.
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "io/file_util.h"
#include "stereo/core/error.h"
#include "stereo/core/io.h"

namespace stereo::io {

using internal::Quote;

cv::Mat ReadImageRaw(const std::string& path) {
  internal::CheckReadable(path);
  cv::Mat raw;
  try {
    // IMREAD_UNCHANGED keeps 16-bit depth and alpha; palette PNGs come back expanded to BGR(A).
    raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw FormatError("cannot decode " + Quote(path) + " as an image: " + e.what());
  }
  if (raw.empty()) {
    throw FormatError("cannot decode " + Quote(path) +
                      ": not an image in a format OpenCV reads, or a corrupt/truncated file");
  }
  return raw;
}

Image ReadImage(const std::string& path) {
  const cv::Mat raw = ReadImageRaw(path);
  try {
    return Image::FromMat(raw, Quote(path));
  } catch (const InvalidArgument& e) {
    // The file decoded but holds something an Image cannot be (2 channels, 32-bit ints...).
    throw FormatError(e.what());
  }
}

void WriteImage(const std::string& path, const cv::Mat& image) {
  if (image.empty()) throw InvalidArgument("WriteImage " + Quote(path) + ": empty image");
  const std::string ext = internal::LowerExtension(path);
  if (ext.empty()) {
    throw InvalidArgument("WriteImage " + Quote(path) + ": no file extension to choose the format from");
  }
  // Encode in memory: the temporary file's name (<path>.tmp.<pid>) has no usable extension.
  std::vector<uchar> buffer;
  bool ok = false;
  try {
    ok = cv::imencode(ext, image, buffer);
  } catch (const cv::Exception& e) {
    throw InvalidArgument("WriteImage " + Quote(path) + ": cannot encode this matrix as " + ext + ": " +
                          e.what());
  }
  if (!ok) throw InvalidArgument("WriteImage " + Quote(path) + ": cannot encode this matrix as " + ext);
  WriteFileAtomic(path, std::string(buffer.begin(), buffer.end()));
}

}  // namespace stereo::io
