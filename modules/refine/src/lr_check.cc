#include "stereo/refine/lr_check.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "lr_check_rows.h"
#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

namespace stereo::refine {

using internal::LrRow;

namespace internal {

void RowHitsScalar(const LrRow& row, unsigned char* hit) {
  std::fill(hit, hit + row.width, 0);
  RowHitsScalarFrom(row, 0, hit);
}

void RowHitsScalarFrom(const LrRow& row, int xr_begin, unsigned char* hit) {
  const int width = row.width;
  const float max_diff = row.max_diff;
  for (int xr = xr_begin; xr < width; ++xr) {
    const float dr = row.right[xr];
    if (!DisparityMap::IsValid(dr)) continue;
    // Candidates c = x - xr with |c - dr| <= max_diff: a superset of whole numbers around dr,
    // clamped (in float, before any int cast, so huge learned values cannot overflow) to the
    // disparity range and to x inside the image; the exact test below decides. No branch in
    // the loop: the hit flags are or-ed (measured 9.5 -> 3 ms per KITTI frame).
    const float lo = std::max({std::ceil(dr - max_diff) - 1.0f, static_cast<float>(row.min_disparity),
                               static_cast<float>(-xr)});
    const float hi = std::min({std::floor(dr + max_diff) + 1.0f, static_cast<float>(row.max_disparity - 1),
                               static_cast<float>(width - 1 - xr)});
    if (!(lo <= hi)) continue;
    const int c_end = static_cast<int>(hi);
    for (int c = static_cast<int>(lo); c <= c_end; ++c) {
      hit[xr + c] |= static_cast<unsigned char>(std::fabs(static_cast<float>(c) - dr) <= max_diff);
    }
  }
}

void RowClassifyScalar(const LrRow& row, const unsigned char* hit) { RowClassifyScalarFrom(row, 0, hit); }

void RowClassifyScalarFrom(const LrRow& row, int x_begin, const unsigned char* hit) {
  const int width = row.width;
  for (int x = x_begin; x < width; ++x) {
    const float d = row.left[x];
    bool consistent = false;
    if (DisparityMap::IsValid(d)) {
      const float xr = std::round(static_cast<float>(x) - d);
      if (xr >= 0.0f && xr < static_cast<float>(width)) {
        const float dr = row.right[static_cast<int>(xr)];
        consistent = DisparityMap::IsValid(dr) && std::fabs(d - dr) <= row.max_diff;
      }
    }
    if (consistent) {
      row.classes[x] = kConsistent;
    } else {
      row.left[x] = DisparityMap::kInvalid;
      row.classes[x] = hit[x] ? kMismatch : kOcclusion;
    }
  }
}

}  // namespace internal

void BeginLeftRightCheck(const LrCheckOptions& options, const cv::Mat& disparity_right, int min_disparity,
                         int max_disparity, const cv::Mat& disparity, cv::Mat* outliers) {
  const std::string stage = "lr_check";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(disparity, stage, "disparity");
  internal::CheckDisparityMat(disparity_right, stage, "disparity_right");
  internal::CheckSize(disparity_right, disparity.cols, disparity.rows, stage, "disparity_right");
  if (max_disparity <= min_disparity) {
    throw InvalidArgument(stage + ": empty disparity range [" + std::to_string(min_disparity) + ", " +
                          std::to_string(max_disparity) + ")");
  }
  outliers->create(disparity.rows, disparity.cols, CV_8UC1);
}

void LeftRightCheckRow(const LrCheckOptions& options, const cv::Mat& disparity_right, int min_disparity,
                       int max_disparity, int y, cv::Mat* disparity, cv::Mat* outliers,
                       std::vector<unsigned char>* hit) {
  static const bool wide = ActiveSimd() == SimdLevel::kAvx512 && internal::HaveLrRowsAvx512();
  static const bool avx2 = !wide && ActiveSimd() == SimdLevel::kAvx2 && internal::HaveLrRowsAvx2();
  const int width = disparity->cols;
  hit->resize(static_cast<size_t>(width) + 1);
  LrRow row{disparity_right.ptr<float>(y), disparity->ptr<float>(y), outliers->ptr<unsigned char>(y),
            width,  min_disparity,           max_disparity,          options.max_diff};
  if (wide) {
    internal::RowHitsAvx512(row, hit->data());
    internal::RowClassifyAvx512(row, hit->data());
  } else if (avx2) {
    internal::RowHitsAvx2(row, hit->data());
    internal::RowClassifyAvx2(row, hit->data());
  } else {
    internal::RowHitsScalar(row, hit->data());
    internal::RowClassifyScalar(row, hit->data());
  }
}

void LeftRightCheck(const LrCheckOptions& options, const cv::Mat& disparity_right,
                    int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers) {
  BeginLeftRightCheck(options, disparity_right, min_disparity, max_disparity, *disparity, outliers);
  ParallelFor(0, disparity->rows, internal::kRowGrain, [&](int y_begin, int y_end) {
    std::vector<unsigned char> hit;
    for (int y = y_begin; y < y_end; ++y) {
      LeftRightCheckRow(options, disparity_right, min_disparity, max_disparity, y, disparity, outliers, &hit);
    }
  });
}

void LrCheckStage::Begin(StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "lr_check", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(), "lr_check",
                      "disparity");
  BeginLeftRightCheck(options_, frame->disparity_right.values, frame->min_disparity, frame->max_disparity,
                      frame->disparity.values, &frame->outliers);
}

void LrCheckStage::Row(StereoFrame* frame, int y, std::vector<unsigned char>* hit) const {
  LeftRightCheckRow(options_, frame->disparity_right.values, frame->min_disparity, frame->max_disparity, y,
                    &frame->disparity.values, &frame->outliers, hit);
}

void LrCheckStage::End(StereoFrame* frame) const {
  if (frame->disparity.confidence.size() == frame->outliers.size() &&
      frame->disparity.confidence.type() == CV_32FC1) {
    // Rejected pixels have no confidence left.
    frame->disparity.confidence.setTo(0.0f, frame->outliers != kConsistent);
  }
}

void LrCheckStage::Run(const Context&, StereoFrame* frame) const {
  Begin(frame);
  ParallelFor(0, frame->disparity.values.rows, internal::kRowGrain, [&](int y_begin, int y_end) {
    std::vector<unsigned char> hit;
    for (int y = y_begin; y < y_end; ++y) Row(frame, y, &hit);
  });
  End(frame);
}

}  // namespace stereo::refine
