// Image files through OpenCV's codecs, with the toolkit's error contract: cv::imread returns an
// empty matrix for both "missing" and "corrupt", so existence and permissions are checked first
// and an empty result afterwards means the content could not be decoded.
#include <algorithm>
#include <cstring>
#include <iterator>
#include <fstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "io/file_util.h"
#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {

using internal::Quote;

namespace {

// cv::imread picks a decoder by content, and some of the decoders compiled into Debian's OpenCV
// abort() on garbage (fuzz_png16 found an assert() in GDCM, the DICOM reader, on a file of
// zeros). So only the formats a stereo user feeds are handed to OpenCV, recognised by their
// signatures: PNG, JPEG, TIFF, BMP and the PNM family (PBM/PGM/PPM, PFM).
bool HasSupportedSignature(const std::string& path) {
  unsigned char head[8] = {0};
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(head), sizeof(head));
  const std::streamsize n = in.gcount();
  auto starts = [&](const char* magic, std::streamsize len) {
    return n >= len && std::memcmp(head, magic, static_cast<size_t>(len)) == 0;
  };
  if (starts("\x89PNG\r\n\x1a\n", 8)) return true;
  if (starts("\xff\xd8\xff", 3)) return true;                     // JPEG
  if (starts("II*\0", 4) || starts("MM\0*", 4)) return true;       // TIFF
  if (starts("BM", 2)) return true;                                // BMP
  return n >= 2 && head[0] == 'P' && std::strchr("123456Ff", head[1]) != nullptr && head[1] != 0;
}

bool IsPng(const std::string& path) {
  unsigned char head[8] = {0};
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(head), sizeof(head));
  return in.gcount() == 8 && std::memcmp(head, "\x89PNG\r\n\x1a\n", 8) == 0;
}

// The PNG file without its iCCP chunks. They only carry a colour profile, which OpenCV ignores
// anyway, and libpng prints "libpng warning: iCCP: known incorrect sRGB profile" to stderr for
// many real files (Middlebury's among them), through --quiet and into Python sessions. A chunk
// list that does not parse is left as it is for the decoder to reject.
std::vector<uchar> PngWithoutIccp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<uchar> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<uchar> out(bytes.begin(), bytes.begin() + std::min<size_t>(8, bytes.size()));
  size_t at = 8;
  while (at + 12 <= bytes.size()) {
    const size_t length = (static_cast<size_t>(bytes[at]) << 24) | (static_cast<size_t>(bytes[at + 1]) << 16) |
                          (static_cast<size_t>(bytes[at + 2]) << 8) | bytes[at + 3];
    if (length > bytes.size() - at - 12) return bytes;  // truncated or corrupt: decoder's business
    const bool iccp = std::memcmp(&bytes[at + 4], "iCCP", 4) == 0;
    if (!iccp) out.insert(out.end(), bytes.begin() + at, bytes.begin() + at + 12 + length);
    at += 12 + length;
  }
  out.insert(out.end(), bytes.begin() + std::min(at, bytes.size()), bytes.end());
  return out;
}

}  // namespace

cv::Mat ReadImageRaw(const std::string& path) {
  internal::CheckReadable(path);
  if (!HasSupportedSignature(path)) {
    throw FormatError("cannot decode " + Quote(path) +
                      ": not a PNG, JPEG, TIFF, BMP or PNM/PFM image (unrecognised file signature)");
  }
  cv::Mat raw;
  try {
    // IMREAD_UNCHANGED keeps 16-bit depth and alpha; palette PNGs come back expanded to BGR(A).
    raw = IsPng(path) ? cv::imdecode(PngWithoutIccp(path), cv::IMREAD_UNCHANGED) : cv::imread(path, cv::IMREAD_UNCHANGED);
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
