// Private to stereo::aggregation: one row of winner-takes-all, the code ComputeWta (wta.cc) runs
// for every row, for kernels that hold a row of summed costs rather than a volume (the fused
// census > sgm > wta kernel), so that their disparities are the staged chain's bit for bit.
#pragma once

#include <cstdint>
#include <vector>

#include "stereo/aggregation/wta.h"

namespace stereo::aggregation::wta_internal {

struct RowScratch {
  std::vector<uint16_t> best, index16;
  std::vector<int32_t> index32;
};

// Row `row` (width pixels of nd uint16 costs each, disparity innermost, pixel x's costs at
// row + x * stride, stride >= nd; minimum disparity dmin) of a cost volume: left-view disparities to left[0, width) and, when right is not null, the right view to
// right[0, width), exactly as ComputeWta writes that row. Options must be valid.
void WtaRowU16(const uint16_t* row, int width, int nd, int stride, int dmin, const WtaOptions& options,
               float* left, float* right, RowScratch* scratch);

}  // namespace stereo::aggregation::wta_internal
