// Census and center-symmetric Census transforms (bit-packed, replicate border).
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "cost_common.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

namespace stereo::census {
namespace {

void CheckCensusWindow(int w, int h, const std::string& what) {
  if (w < 1 || h < 1 || w > kMaxCensusWindow || h > kMaxCensusWindow || w % 2 == 0 || h % 2 == 0 ||
      w * h == 1) {
    throw InvalidArgument(what + ": window must be odd, 1..9 on each side and not 1x1, got " +
                          std::to_string(w) + "x" + std::to_string(h));
  }
}

// One comparison of the transform: bit `bit` of a pixel is (I(p + a) < I(p + b)).
struct BitPair {
  int ax, ay, bx, by;
};

// Runs the comparisons on a replicate-padded copy of the image, row-parallel. For a fixed bit
// the loop over x reads two contiguous rows and ORs into a contiguous descriptor row, which the
// compiler vectorises.
void Transform(const cv::Mat& gray, int w, int h, const std::vector<BitPair>& pairs,
               CensusDescriptors* out) {
  const int rx = w / 2, ry = h / 2;
  cv::Mat padded;
  cv::copyMakeBorder(gray, padded, ry, ry, rx, rx, cv::BORDER_REPLICATE);
  out->width = gray.cols;
  out->height = gray.rows;
  out->num_bits = static_cast<int>(pairs.size());
  out->num_words = (out->num_bits + 63) / 64;
  out->bits.assign(static_cast<size_t>(out->num_words) * out->width * out->height, 0);
  const int width = out->width;
  ParallelFor(0, out->height, kRowGrain, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int i = 0; i < out->num_bits; ++i) {
        const BitPair& p = pairs[i];
        const float* a = padded.ptr<float>(y + ry + p.ay) + rx + p.ax;
        const float* b = padded.ptr<float>(y + ry + p.by) + rx + p.bx;
        uint64_t* dst = out->row(i / 64, y);
        const int shift = i % 64;
        for (int x = 0; x < width; ++x) dst[x] |= static_cast<uint64_t>(a[x] < b[x]) << shift;
      }
    }
  });
}

cv::Mat CheckedGray(const cv::Mat& gray, int w, int h, const std::string& what) {
  CheckCensusWindow(w, h, what);
  if (gray.empty() || gray.type() != CV_32FC1) {
    throw InvalidArgument(what + ": expected a non-empty CV_32FC1 gray image");
  }
  if (gray.cols < w || gray.rows < h) {
    throw InvalidArgument(what + ": image of " + std::to_string(gray.cols) + "x" +
                          std::to_string(gray.rows) + " is smaller than the " + std::to_string(w) +
                          "x" + std::to_string(h) + " window");
  }
  return gray;
}

}  // namespace

void CensusTransform(const Context& context, const cv::Mat& gray, int window_w, int window_h,
                     CensusDescriptors* out) {
  const cv::Mat g = CheckedGray(gray, window_w, window_h, "census transform");
  std::vector<BitPair> pairs;
  for (int dy = -window_h / 2; dy <= window_h / 2; ++dy) {
    for (int dx = -window_w / 2; dx <= window_w / 2; ++dx) {
      if (dx != 0 || dy != 0) pairs.push_back({dx, dy, 0, 0});
    }
  }
  CheckMemoryBudget(context, pairs.size() > 64 ? 16 * g.total() : 8 * g.total(), "census descriptors");
  Transform(g, window_w, window_h, pairs, out);
}

void CenterSymmetricCensusTransform(const Context& context, const cv::Mat& gray, int window_w,
                                    int window_h, CensusDescriptors* out) {
  const cv::Mat g = CheckedGray(gray, window_w, window_h, "cs_census transform");
  std::vector<BitPair> pairs;
  const int half = (window_w * window_h - 1) / 2;
  for (int i = 0; i < half; ++i) {
    const int dx = i % window_w - window_w / 2, dy = i / window_w - window_h / 2;
    pairs.push_back({dx, dy, -dx, -dy});
  }
  CheckMemoryBudget(context, 8 * g.total(), "cs_census descriptors");
  Transform(g, window_w, window_h, pairs, out);
}

bool CensusOptions::IsValid(std::string* error) const {
  try {
    CheckCensusWindow(window_w, window_h, "census");
  } catch (const InvalidArgument& e) {
    *error = std::string(e.what()) + " (options w, h)";
    return false;
  }
  return true;
}

bool CsCensusOptions::IsValid(std::string* error) const {
  try {
    CheckCensusWindow(window_w, window_h, "cs_census");
  } catch (const InvalidArgument& e) {
    *error = std::string(e.what()) + " (options w, h)";
    return false;
  }
  return true;
}

bool AdCensusOptions::IsValid(std::string* error) const {
  if (!(lambda_ad > 0.0f) || !std::isfinite(lambda_ad)) {
    *error = "lambda_ad must be a finite value > 0, got " + std::to_string(lambda_ad);
    return false;
  }
  if (!(lambda_census > 0.0f) || !std::isfinite(lambda_census)) {
    *error = "lambda_census must be a finite value > 0, got " + std::to_string(lambda_census);
    return false;
  }
  try {
    CheckCensusWindow(window_w, window_h, "adcensus");
  } catch (const InvalidArgument& e) {
    *error = std::string(e.what()) + " (options w, h)";
    return false;
  }
  return true;
}

}  // namespace stereo::census
