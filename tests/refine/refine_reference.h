// Naive references for lr_check, fill and median, shared by the refine tests and the sgm-preset
// integration test. Plain transcriptions of the rules in lr_check.h, fill.h and median.h.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/frame.h"
#include "stereo/refine/fill.h"

namespace stereo::refine::testing {

// Left-right check of lr_check.h: `left` checked in place, `classes` = outlier classes.
inline void ReferenceLrCheck(float max_diff, const cv::Mat& right, int min_d, int max_d, cv::Mat* left,
                             cv::Mat* classes) {
  const int w = left->cols;
  *classes = cv::Mat(left->rows, w, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < left->rows; ++y) {
    for (int x = 0; x < w; ++x) {
      const float d = left->at<float>(y, x);
      bool ok = false;
      if (!std::isnan(d)) {
        const float xr = std::round(x - d);
        if (xr >= 0 && xr < w) {
          const float dr = right.at<float>(y, static_cast<int>(xr));
          ok = !std::isnan(dr) && std::fabs(d - dr) <= max_diff;
        }
      }
      if (ok) continue;
      left->at<float>(y, x) = NAN;
      bool mismatch = false;
      for (int c = min_d; c < max_d; ++c) {
        const int xr = x - c;
        if (xr < 0 || xr >= w) continue;
        const float dr = right.at<float>(y, xr);
        if (!std::isnan(dr) && std::fabs(static_cast<float>(c) - dr) <= max_diff) mismatch = true;
      }
      classes->at<unsigned char>(y, x) = mismatch ? kMismatch : kOcclusion;
    }
  }
}

// Hole filling of fill.h.
inline float L1(const cv::Mat& g, int y, int x0, int x1) {
  float s = 0;
  for (int c = 0; c < g.channels(); ++c) {
    s += std::fabs(g.ptr<float>(y)[x0 * g.channels() + c] - g.ptr<float>(y)[x1 * g.channels() + c]);
  }
  return s;
}

inline cv::Mat ReferenceFill(const FillOptions& o, const cv::Mat& guide, const cv::Mat& classes,
                             const cv::Mat& in) {
  cv::Mat out = in.clone();
  for (int y = 0; y < in.rows; ++y) {
    for (int x = 0; x < in.cols; ++x) {
      if (!std::isnan(in.at<float>(y, x))) continue;
      const int cls = classes.empty() ? static_cast<int>(kOcclusion) : classes.at<unsigned char>(y, x);
      if (o.only_classified && cls == kConsistent) continue;
      int l = x - 1, r = x + 1;
      while (l >= 0 && std::isnan(in.at<float>(y, l))) --l;
      while (r < in.cols && std::isnan(in.at<float>(y, r))) ++r;
      const bool has_l = l >= 0, has_r = r < in.cols;
      if (!has_l && !has_r) continue;
      if (!has_l) { out.at<float>(y, x) = in.at<float>(y, r); continue; }
      if (!has_r) { out.at<float>(y, x) = in.at<float>(y, l); continue; }
      const float dl = in.at<float>(y, l), dr = in.at<float>(y, r);
      float v;
      if (cls != kMismatch) {
        v = std::min(dl, dr);
      } else if (o.mismatch == MismatchFill::kColor) {
        const float cl = L1(guide, y, x, l), cr = L1(guide, y, x, r);
        v = cl < cr ? dl : (cr < cl ? dr : std::min(dl, dr));
      } else {
        v = dl + (dr - dl) * static_cast<float>(x - l) / static_cast<float>(r - l);
      }
      out.at<float>(y, x) = v;
    }
  }
  return out;
}

// NaN-aware median of median.h.
inline cv::Mat ReferenceMedian(int k, bool fill_holes, const cv::Mat& in) {
  cv::Mat out(in.size(), CV_32FC1);
  for (int y = 0; y < in.rows; ++y) {
    for (int x = 0; x < in.cols; ++x) {
      std::vector<float> v;
      for (int yy = y - k / 2; yy <= y + k / 2; ++yy)
        for (int xx = x - k / 2; xx <= x + k / 2; ++xx)
          if (yy >= 0 && yy < in.rows && xx >= 0 && xx < in.cols && !std::isnan(in.at<float>(yy, xx)))
            v.push_back(in.at<float>(yy, xx));
      std::sort(v.begin(), v.end());
      float m = NAN;
      if (!v.empty()) m = v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
      out.at<float>(y, x) = (!fill_holes && std::isnan(in.at<float>(y, x))) ? NAN : m;
    }
  }
  return out;
}

}  // namespace stereo::refine::testing
