// Portable Float Map: "Pf" (1 channel) / "PF" (3 channels), then width, height and scale as
// text separated by whitespace, one whitespace byte (or "\r\n"), then width*height*channels
// float32 values, rows bottom-to-top. The sign of the scale gives the byte order
// (negative = little-endian); its magnitude carries no meaning for disparities.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "io/file_util.h"
#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using internal::Quote;

// Limits that keep a corrupt header from requesting absurd allocations.
constexpr uint64_t kMaxPixels = 1000000000;  // 1e9 pixels
constexpr uint64_t kMaxDimension = 1u << 30;

bool HostIsLittleEndian() {
  const uint32_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

class HeaderParser {
 public:
  HeaderParser(const std::string& path, const std::string& bytes) : path_(path), bytes_(bytes) {}

  // Next whitespace-delimited token (skipping leading whitespace); FormatError at end of file.
  std::string Token(const char* what) {
    while (pos_ < bytes_.size() && IsSpace(bytes_[pos_])) ++pos_;
    const size_t begin = pos_;
    // Header tokens are short; a cap stops a binary file from being scanned as one token.
    while (pos_ < bytes_.size() && !IsSpace(bytes_[pos_]) && pos_ - begin < 64) ++pos_;
    if (begin == pos_) throw FormatError(Quote(path_) + ": PFM header ends before the " + std::string(what));
    return bytes_.substr(begin, pos_ - begin);
  }

  uint64_t Dimension(const char* what) {
    const std::string token = Token(what);
    uint64_t value = 0;
    for (char c : token) {
      if (c < '0' || c > '9') {
        throw FormatError(Quote(path_) + ": PFM " + what + " '" + token + "' is not a positive integer");
      }
      value = value * 10 + static_cast<uint64_t>(c - '0');
      if (value > kMaxDimension) {
        throw FormatError(Quote(path_) + ": PFM " + what + " '" + token + "' exceeds the limit of " +
                          std::to_string(kMaxDimension));
      }
    }
    if (value == 0) throw FormatError(Quote(path_) + ": PFM " + what + " is 0, expected a positive integer");
    return value;
  }

  double Scale() {
    const std::string token = Token("scale");
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size() || !std::isfinite(value) || value == 0.0) {
      throw FormatError(Quote(path_) + ": PFM scale '" + token +
                        "' is not a non-zero finite number (its sign gives the byte order)");
    }
    return value;
  }

  size_t pos() const { return pos_; }

 private:
  const std::string& path_;
  const std::string& bytes_;
  size_t pos_ = 0;
};

}  // namespace

cv::Mat ReadPfm(const std::string& path) {
  const std::string bytes = internal::ReadFileBytes(path);
  HeaderParser parser(path, bytes);
  const std::string magic = parser.Token("magic");
  int channels = 0;
  if (magic == "Pf") {
    channels = 1;
  } else if (magic == "PF") {
    channels = 3;
  } else {
    throw FormatError(Quote(path) + ": not a PFM file (magic '" + magic.substr(0, 8) +
                      "', expected 'Pf' or 'PF')");
  }
  const uint64_t width = parser.Dimension("width");
  const uint64_t height = parser.Dimension("height");
  if (width * height > kMaxPixels) {  // both <= 2^30, so the product cannot overflow
    throw FormatError(Quote(path) + ": PFM header says " + std::to_string(width) + "x" +
                      std::to_string(height) + " pixels, more than the limit of 1e9");
  }
  const double scale = parser.Scale();
  const uint64_t expected = width * height * static_cast<uint64_t>(channels) * sizeof(float);

  // Exactly one whitespace byte (or a "\r\n" pair) separates the header from the data.
  size_t data_begin = parser.pos();
  const uint64_t after_scale = bytes.size() - data_begin;
  if (after_scale == expected + 2 && bytes[data_begin] == '\r' && bytes[data_begin + 1] == '\n') {
    data_begin += 2;
  } else if (after_scale >= 1 && IsSpace(bytes[data_begin])) {
    data_begin += 1;
  } else if (after_scale != 0) {
    throw FormatError(Quote(path) + ": PFM scale is not followed by whitespace");
  }
  const uint64_t actual = bytes.size() - data_begin;
  if (actual != expected) {
    throw FormatError(Quote(path) + ": PFM header says " + std::to_string(width) + "x" +
                      std::to_string(height) + "x" + std::to_string(channels) + " floats (" +
                      std::to_string(expected) + " bytes) but the file holds " + std::to_string(actual) +
                      " bytes of data");
  }

  const int rows = static_cast<int>(height), cols = static_cast<int>(width);
  cv::Mat values(rows, cols, CV_MAKETYPE(CV_32F, channels));
  const bool swap = (scale < 0) != HostIsLittleEndian();
  const size_t row_bytes = static_cast<size_t>(width) * channels * sizeof(float);
  for (int y = 0; y < rows; ++y) {
    // File row 0 is the bottom image row.
    const char* src = bytes.data() + data_begin + static_cast<size_t>(rows - 1 - y) * row_bytes;
    unsigned char* dst = values.ptr<unsigned char>(y);
    std::memcpy(dst, src, row_bytes);
    if (swap) {
      for (size_t i = 0; i < row_bytes; i += 4) {
        std::swap(dst[i], dst[i + 3]);
        std::swap(dst[i + 1], dst[i + 2]);
      }
    }
  }
  return values;
}

void WritePfm(const std::string& path, const cv::Mat& values) {
  if (values.empty() || (values.type() != CV_32FC1 && values.type() != CV_32FC3)) {
    throw InvalidArgument("WritePfm " + Quote(path) + ": expected a non-empty CV_32FC1 or CV_32FC3 matrix");
  }
  const int channels = values.channels();
  std::string content = std::string(channels == 1 ? "Pf" : "PF") + "\n" + std::to_string(values.cols) +
                        " " + std::to_string(values.rows) + "\n-1\n";
  const size_t header = content.size();
  const size_t row_bytes = static_cast<size_t>(values.cols) * channels * sizeof(float);
  content.resize(header + row_bytes * values.rows);
  const bool swap = !HostIsLittleEndian();
  for (int y = 0; y < values.rows; ++y) {
    char* dst = content.data() + header + static_cast<size_t>(values.rows - 1 - y) * row_bytes;
    std::memcpy(dst, values.ptr<char>(y), row_bytes);
    if (swap) {
      for (size_t i = 0; i < row_bytes; i += 4) {
        std::swap(dst[i], dst[i + 3]);
        std::swap(dst[i + 1], dst[i + 2]);
      }
    }
  }
  WriteFileAtomic(path, content);
}

}  // namespace stereo::io
