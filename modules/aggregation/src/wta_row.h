// Private to stereo::aggregation: one row of winner-takes-all, the code ComputeWta (wta.cc) runs
// for every row, for kernels that hold a row of summed costs rather than a volume (the fused
// census > sgm > wta kernel), so that their disparities are the staged chain's bit for bit.
#pragma once

#include <cstdint>
#include <vector>

#include "stereo/aggregation/wta.h"

namespace stereo::aggregation::wta_internal {

// The chunked right-view searches (wta_avx512.h, wta.cc's AVX2 form) hold disparity indices plus
// up to 32 lanes in int16: they run for fewer disparities than this.
constexpr int kChunkedMaxDisparities = 32000;

struct RowScratch {
  std::vector<uint16_t> best, index16;
  std::vector<int32_t> index32;
};

// Row `row` (width pixels of nd uint16 costs each, disparity innermost, pixel x's costs at
// row + x * stride, stride >= nd; minimum disparity dmin) of a cost volume: left-view disparities to left[0, width) and, when right is not null, the right view to
// right[0, width), exactly as ComputeWta writes that row. Options must be valid.
void WtaRowU16(const uint16_t* row, int width, int nd, int stride, int dmin, const WtaOptions& options,
               float* left, float* right, RowScratch* scratch);

// WtaRowU16's plain AVX-512 path (no uniqueness, no sub-pixel fit) for a row that arrives in parts,
// as a sweep produces its pixels: a kernel then holds one part (in cache) instead of the row.
// The same disparities as WtaRowU16, bit for bit. Use: Begin, Add every part once (in ascending x,
// or all in descending x), Finish.
class RowWinnersByParts {
 public:
  // Whether it gives WtaRowU16's result: AVX-512 kernels active, plain options, nd < 32000.
  static bool Applies(const WtaOptions& options, int nd);

  // A new row; `ascending`: the parts come in ascending x (else descending).
  void Begin(int width, int nd, int stride, int dmin, bool right, bool ascending);
  // Pixels [x_begin, x_end), pixel x's nd costs at part + (x - x_begin) * stride.
  void Add(const uint16_t* part, int x_begin, int x_end);
  // Writes the row's disparities: left[0, width) and, if Begin's `right`, right[0, width).
  void Finish(float* left, float* right);

 private:
  int width_ = 0, nd_ = 0, stride_ = 0, dmin_ = 0;
  bool right_ = false, ascending_ = true;
  std::vector<uint16_t> left_winners_;
  // The right view's running minimum and winner per output position q (wta_avx512.h's chunks).
  std::vector<uint16_t> right_min_, right_index_;
};

}  // namespace stereo::aggregation::wta_internal
