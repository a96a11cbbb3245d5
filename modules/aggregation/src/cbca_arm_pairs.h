// Private to cbca's long-arm form (cbca_long_arms.cc): both images' cross arms of one direction
// pair laid out for the prefix-sum line stages, the right image's reversed along the disparity.
#pragma once

#include <algorithm>
#include <climits>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

namespace stereo::aggregation::cbca_internal {

constexpr int16_t kNoArm = INT16_MAX;  // right-image arm where x - d leaves the image

// Arms of both images for one direction pair (left/right or up/down), as seen from a left pixel:
//   near(y, x): the left image's arms at (x, y);
//   far(y, j): the right image's arms at (y, x - d) for j = W - 1 - x + d + offset (reversed, so
//   consecutive disparities of one pixel are consecutive in memory), kNoArm outside the image or
//   when the right image is not used.
struct ArmPair {
  int w = 0, stride = 0, offset = 0;
  std::vector<int16_t> near_lo, near_hi;  // H x W
  std::vector<int16_t> far_lo, far_hi;    // H x stride

  // Fills the vectors, keeping their capacity (a stage reuses one ArmPair from frame to frame).
  void Build(const cv::Mat& left_lo, const cv::Mat& left_hi, const cv::Mat* right_lo,
             const cv::Mat* right_hi, int dmin, int nd) {
    const int h = left_lo.rows;
    w = left_lo.cols;
    // j = W - 1 - x + dmin + k over x in [0, W), k in [0, nd).
    const int j_min = std::min(0, dmin), j_max = std::max(w - 1, w - 2 + dmin + nd);
    offset = -j_min;
    stride = j_max - j_min + 1;
    near_lo.resize(static_cast<size_t>(w) * h);
    near_hi.resize(near_lo.size());
    far_lo.assign(static_cast<size_t>(stride) * h, kNoArm);
    far_hi.assign(far_lo.size(), kNoArm);
    for (int y = 0; y < h; ++y) {
      std::memcpy(&near_lo[static_cast<size_t>(y) * w], left_lo.ptr<int16_t>(y), w * sizeof(int16_t));
      std::memcpy(&near_hi[static_cast<size_t>(y) * w], left_hi.ptr<int16_t>(y), w * sizeof(int16_t));
      if (right_lo == nullptr) continue;
      const int16_t* rl = right_lo->ptr<int16_t>(y);
      const int16_t* rh = right_hi->ptr<int16_t>(y);
      int16_t* fl = &far_lo[static_cast<size_t>(y) * stride + offset + w - 1];
      int16_t* fh = &far_hi[static_cast<size_t>(y) * stride + offset + w - 1];
      for (int xr = 0; xr < w; ++xr) {
        fl[-xr] = rl[xr];
        fh[-xr] = rh[xr];
      }
    }
  }
  // Far arms of left pixel (x, y) at disparity index k are at FarLo(y, x, dmin)[k].
  const int16_t* FarLo(int y, int x, int dmin) const {
    return &far_lo[static_cast<size_t>(y) * stride + offset + w - 1 - x + dmin];
  }
  const int16_t* FarHi(int y, int x, int dmin) const {
    return &far_hi[static_cast<size_t>(y) * stride + offset + w - 1 - x + dmin];
  }
};

}  // namespace stereo::aggregation::cbca_internal
