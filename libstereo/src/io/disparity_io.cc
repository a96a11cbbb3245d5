// Disparity files. Every format's "no value" marker becomes NaN here, and back on writing.
#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdint>
#include <sstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "io/file_util.h"
#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using internal::Quote;

constexpr float kKittiScale = 256.0f;
constexpr float kKittiMaxDisparity = 255.99f;

bool LooksLikePfm(const std::string& path) {
  if (internal::LowerExtension(path) == ".pfm") return true;
  const std::string bytes = internal::ReadFilePrefix(path, 2);
  return bytes == "Pf" || bytes == "PF";
}

// Reduces a decoded PNG to one channel. Palette files decode to BGR(A) with equal channels
// (gray palettes); anything with really different channels is not a disparity map.
cv::Mat SingleChannel(const cv::Mat& raw, const std::string& path) {
  if (raw.channels() == 1) return raw;
  if (raw.channels() != 3 && raw.channels() != 4) {
    throw FormatError(Quote(path) + ": disparity image has " + std::to_string(raw.channels()) +
                      " channels, expected 1 (or a gray palette)");
  }
  std::vector<cv::Mat> planes;
  cv::split(raw, planes);
  for (int c = 1; c < 3; ++c) {
    if (cv::countNonZero(planes[c] != planes[0]) != 0) {
      throw FormatError(Quote(path) + ": disparity image has " + std::to_string(raw.channels()) +
                        " channels that differ, expected gray values (a gray palette)");
    }
  }
  return planes[0];
}

// value / scale, 0 = invalid.
DisparityMap FromScaledInts(const cv::Mat& plane, float scale) {
  DisparityMap map;
  plane.convertTo(map.values, CV_32F, 1.0 / scale);
  map.values.setTo(DisparityMap::kInvalid, plane == 0);
  return map;
}

void CheckWritable(const DisparityMap& disparity, const std::string& path) {
  if (disparity.empty() || disparity.values.type() != CV_32FC1) {
    throw InvalidArgument("writing " + Quote(path) + ": expected a non-empty CV_32FC1 disparity map");
  }
}

}  // namespace

DisparityMap ReadKittiDisparity(const std::string& path) {
  const cv::Mat raw = ReadImageRaw(path);
  if (raw.depth() != CV_16U || raw.channels() != 1) {
    throw FormatError(Quote(path) + ": KITTI disparity must be a 1-channel 16-bit PNG, got " +
                      std::to_string(raw.channels()) + " channel(s) of " +
                      (raw.depth() == CV_8U ? "8" : raw.depth() == CV_16U ? "16" : "other") + "-bit data");
  }
  return FromScaledInts(raw, kKittiScale);
}

DisparityMap ReadScaledPngDisparity(const std::string& path, float scale) {
  if (!(scale > 0.0f) || !std::isfinite(scale)) {
    std::ostringstream message;
    message << "ReadScaledPngDisparity " << Quote(path) << ": scale " << scale
            << " must be positive (Middlebury 2001: 8 or 16, 2003: 4, 2005/2006 full: 1, half: 2, third: 3)";
    throw InvalidArgument(message.str());
  }
  const cv::Mat raw = ReadImageRaw(path);
  if (raw.depth() != CV_8U && raw.depth() != CV_16U) {
    throw FormatError(Quote(path) + ": scaled disparity image must hold 8- or 16-bit integers");
  }
  return FromScaledInts(SingleChannel(raw, path), scale);
}

DisparityMap ReadDisparity(const std::string& path, float png_scale) {
  internal::CheckReadable(path);
  if (LooksLikePfm(path)) {
    const cv::Mat values = ReadPfm(path);
    if (values.channels() != 1) {
      throw FormatError(Quote(path) + ": disparity PFM must have 1 channel ('Pf'), got 3 ('PF')");
    }
    DisparityMap map;
    map.values = values;
    // INF (Middlebury/ETH3D "unknown") and NaN both become NaN; cv::patchNaNs only handles NaN.
    for (int y = 0; y < map.values.rows; ++y) {
      float* row = map.values.ptr<float>(y);
      for (int x = 0; x < map.values.cols; ++x) {
        if (!std::isfinite(row[x])) row[x] = DisparityMap::kInvalid;
      }
    }
    return map;
  }
  const cv::Mat raw = ReadImageRaw(path);
  // 16-bit PNGs always follow the KITTI convention; png_scale is only for 8-bit files.
  if (raw.depth() == CV_16U) return ReadKittiDisparity(path);
  if (raw.depth() != CV_8U) {
    throw FormatError(Quote(path) + ": disparity image must be PFM, 16-bit PNG (KITTI) or 8-bit PNG");
  }
  if (!(png_scale > 0.0f)) {
    throw InvalidArgument(Quote(path) +
                          " is an 8-bit disparity image: pass its scale (png_scale > 0; Middlebury 2001: 8 or "
                          "16, 2003: 4, 2005/2006 full: 1, half: 2, third: 3)");
  }
  return FromScaledInts(SingleChannel(raw, path), png_scale);
}

void WriteKittiDisparity(const std::string& path, const DisparityMap& disparity) {
  CheckWritable(disparity, path);
  cv::Mat encoded(disparity.height(), disparity.width(), CV_16UC1);
  for (int y = 0; y < encoded.rows; ++y) {
    const float* src = disparity.values.ptr<float>(y);
    uint16_t* dst = encoded.ptr<uint16_t>(y);
    for (int x = 0; x < encoded.cols; ++x) {
      const float d = src[x];
      if (!DisparityMap::IsValid(d)) {
        dst[x] = 0;
        continue;
      }
      if (d < 0.0f || d > kKittiMaxDisparity) {
        std::ostringstream message;
        message << "writing KITTI PNG " << Quote(path) << ": disparity " << d << " at (x=" << x << ", y=" << y
                << ") is outside [0, 255.99], the range a 16-bit PNG with scale 256 stores";
        throw InvalidArgument(message.str());
      }
      // 0 means invalid, so tiny valid disparities are stored as the smallest code, 1/256.
      const long code = std::lround(static_cast<double>(d) * kKittiScale);
      dst[x] = static_cast<uint16_t>(std::min<long>(std::max<long>(code, 1), 65535));
    }
  }
  std::vector<uchar> buffer;
  if (!cv::imencode(".png", encoded, buffer)) {
    throw IoError("writing KITTI PNG " + Quote(path) + ": PNG encoding failed");
  }
  WriteFileAtomic(path, std::string(buffer.begin(), buffer.end()));
}

void WriteDisparity(const std::string& path, const DisparityMap& disparity) {
  CheckWritable(disparity, path);
  const std::string ext = internal::LowerExtension(path);
  if (ext == ".pfm") {
    // Middlebury convention: INF = unknown.
    cv::Mat values = disparity.values.clone();
    for (int y = 0; y < values.rows; ++y) {
      float* row = values.ptr<float>(y);
      for (int x = 0; x < values.cols; ++x) {
        if (!DisparityMap::IsValid(row[x])) row[x] = std::numeric_limits<float>::infinity();
      }
    }
    WritePfm(path, values);
  } else if (ext == ".png") {
    WriteKittiDisparity(path, disparity);
  } else {
    throw InvalidArgument("WriteDisparity " + Quote(path) + ": extension '" + ext +
                          "' not supported, expected .pfm (Middlebury float) or .png (KITTI 16-bit)");
  }
}

}  // namespace stereo::io
