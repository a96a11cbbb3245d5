// Middlebury 2014/2021 and ETH3D calib.txt: one `key=value` per line, e.g.
//   cam0=[999.421 0 294.182; 0 999.421 252.932; 0 0 1]
//   doffs=32.778   baseline=193.001   width=741   height=497   ndisp=70   vmin=7   vmax=65
// Unknown keys (isint, dyavg, dymax, future additions) are accepted and ignored.
#include <cmath>
#include <cstdlib>
#include <map>
#include <sstream>
#include <vector>

#include "io/file_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using internal::Quote;

std::string Trim(const std::string& text) {
  const size_t begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  const size_t end = text.find_last_not_of(" \t\r\n");
  return text.substr(begin, end - begin + 1);
}

struct Entry {
  std::string value;
  int line = 0;
};

class CalibParser {
 public:
  CalibParser(const std::string& path, const std::string& text) : path_(path) {
    std::istringstream lines(text);
    std::string line;
    int number = 0;
    while (std::getline(lines, line)) {
      ++number;
      const std::string trimmed = Trim(line);
      if (trimmed.empty() || trimmed[0] == '#') continue;
      const size_t eq = trimmed.find('=');
      if (eq == std::string::npos) {
        throw FormatError(Quote(path) + " line " + std::to_string(number) + ": expected key=value, got '" +
                          trimmed.substr(0, 80) + "'");
      }
      entries_[Trim(trimmed.substr(0, eq))] = Entry{Trim(trimmed.substr(eq + 1)), number};
    }
  }

  bool Has(const std::string& key) const { return entries_.count(key) != 0; }

  double Number(const std::string& key) const {
    const Entry& entry = Get(key);
    return ParseNumber(key, entry.value, entry.line);
  }

  int Integer(const std::string& key) const {
    const Entry& entry = Get(key);
    const double value = ParseNumber(key, entry.value, entry.line);
    if (value != std::floor(value) || std::fabs(value) > 1e9) {
      throw FormatError(Where(key, entry.line) + ": value '" + entry.value + "' is not an integer");
    }
    return static_cast<int>(value);
  }

  // "[a b c; d e f; g h i]" -> 9 numbers, row-major.
  std::vector<double> Matrix(const std::string& key) const {
    const Entry& entry = Get(key);
    std::string text = entry.value;
    if (text.size() < 2 || text.front() != '[' || text.back() != ']') {
      throw FormatError(Where(key, entry.line) + ": expected a 3x3 matrix '[f 0 cx; 0 f cy; 0 0 1]', got '" +
                        text + "'");
    }
    text = text.substr(1, text.size() - 2);
    for (char& c : text) {
      if (c == ';' || c == ',') c = ' ';
    }
    std::istringstream stream(text);
    std::vector<double> values;
    std::string token;
    while (stream >> token) values.push_back(ParseNumber(key, token, entry.line));
    if (values.size() != 9) {
      throw FormatError(Where(key, entry.line) + ": expected 9 matrix entries, got " +
                        std::to_string(values.size()));
    }
    return values;
  }

 private:
  const Entry& Get(const std::string& key) const {
    const auto it = entries_.find(key);
    if (it == entries_.end()) throw FormatError(Quote(path_) + ": missing required key '" + key + "'");
    return it->second;
  }
  std::string Where(const std::string& key, int line) const {
    return Quote(path_) + " line " + std::to_string(line) + " (" + key + ")";
  }
  double ParseNumber(const std::string& key, const std::string& text, int line) const {
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(value)) {
      throw FormatError(Where(key, line) + ": '" + text + "' is not a finite number");
    }
    return value;
  }

  std::string path_;
  std::map<std::string, Entry> entries_;
};

}  // namespace

MiddleburyCalib ReadMiddleburyCalib(const std::string& path) {
  const CalibParser parser(path, internal::ReadFileBytes(path, /*max_bytes=*/1 << 20));
  MiddleburyCalib calib;
  const std::vector<double> cam0 = parser.Matrix("cam0");
  calib.focal_px = cam0[0];
  calib.cx0 = cam0[2];
  calib.cy0 = cam0[5];
  if (!(calib.focal_px > 0.0)) {
    throw FormatError(Quote(path) + ": cam0 focal length " + std::to_string(calib.focal_px) +
                      " must be positive");
  }
  calib.baseline = parser.Number("baseline");
  if (!(calib.baseline > 0.0)) {
    throw FormatError(Quote(path) + ": baseline " + std::to_string(calib.baseline) + " must be positive");
  }
  // doffs and cam1 describe the same offset; either one may be missing.
  const bool has_cam1 = parser.Has("cam1");
  if (has_cam1) calib.cx1 = parser.Matrix("cam1")[2];
  if (parser.Has("doffs")) {
    calib.doffs = parser.Number("doffs");
    if (!has_cam1) calib.cx1 = calib.cx0 + calib.doffs;
  } else {
    calib.cx1 = has_cam1 ? calib.cx1 : calib.cx0;
    calib.doffs = calib.cx1 - calib.cx0;
  }
  if (parser.Has("width")) calib.width = parser.Integer("width");
  if (parser.Has("height")) calib.height = parser.Integer("height");
  if (parser.Has("ndisp")) calib.ndisp = parser.Integer("ndisp");
  if (calib.width < 0 || calib.height < 0 || calib.ndisp < 0) {
    throw FormatError(Quote(path) + ": width, height and ndisp must not be negative");
  }
  if (parser.Has("vmin") && parser.Has("vmax")) {
    // Conservative integer bounds in case a file stores fractional values.
    calib.vmin = static_cast<int>(std::floor(parser.Number("vmin")));
    calib.vmax = static_cast<int>(std::ceil(parser.Number("vmax")));
    calib.has_vmin_vmax = true;
  }
  if (parser.Has("isint")) {
    const int isint = parser.Integer("isint");
    if (isint != 0 && isint != 1) {
      throw FormatError(Quote(path) + ": isint must be 0 or 1, got " + std::to_string(isint));
    }
    calib.isint = isint == 1;
  }
  return calib;
}

cv::Mat DepthFromDisparity(const MiddleburyCalib& calib, const DisparityMap& disparity) {
  if (disparity.empty() || disparity.values.type() != CV_32FC1) {
    throw InvalidArgument("DepthFromDisparity: expected a non-empty CV_32FC1 disparity map");
  }
  if (!(calib.focal_px > 0.0) || !(calib.baseline > 0.0)) {
    throw InvalidArgument("DepthFromDisparity: calibration needs focal_px > 0 and baseline > 0");
  }
  cv::Mat depth(disparity.values.size(), CV_32FC1);
  const double numerator = calib.baseline * calib.focal_px;
  for (int y = 0; y < depth.rows; ++y) {
    const float* d = disparity.values.ptr<float>(y);
    float* z = depth.ptr<float>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const double denominator = static_cast<double>(d[x]) + calib.doffs;
      // Points at or behind infinity (d + doffs <= 0) have no depth.
      z[x] = DisparityMap::IsValid(d[x]) && denominator > 0.0 ? static_cast<float>(numerator / denominator)
                                                              : DisparityMap::kInvalid;
    }
  }
  return depth;
}

}  // namespace stereo::io
