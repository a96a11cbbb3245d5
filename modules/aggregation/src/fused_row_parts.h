// Private to the fused kernels (one-pass and bounded): a second sweep's row with the plain WTA
// taken part by part (wta_row.h's RowWinnersByParts), for rows of sums too large for L2. The sums
// of each part go to a part-sized buffer and on to the winners, never to a whole row.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "sgm_internal.h"
#include "stereo/aggregation/wta.h"
#include "wta_row.h"

namespace stereo::aggregation::fused_internal {

// Pixels per part: ~32 KB of sums (D = 256: 64 pixels, D = 512: 32), which the WTA reads back
// from L1 / L2 instead of a whole row from L3. (8 to 64 KB parts measured level at 1500x1000,
// D = 256.)
inline int PartPixels(int stride) { return std::clamp(32768 / (2 * stride), 16, 64); }

// Rows of sums larger than this go by parts (the row no longer fits L2 beside the sweep's path
// rings, ~1.1 MB at 1500x1000, D = 256). Measured on Zen 5 class (1 MB L2), fused kernel,
// alternated with the row-at-once form (ABBA): 2964x2000, D = 512 (3 MB rows) 2 threads 715.2 ->
// 670.1 ms, 1 thread 1353.7 -> 1300.3; 1500x1000, D = 256 (768 KB) 2 threads 97.3 -> 91.9 and
// 100.3 -> 94.1, 1 thread 177.2 -> 172.5; but KITTI, D = 128 (318 KB) 15.3 -> 15.7 (2 threads),
// 30.7 -> 31.3 (1 thread): there the whole row stays in L2, and the parts only add their set-up
// (the sweep's per-part start, the right view's chunks visited once per part).
constexpr size_t kRowPartsMinBytes = size_t{1} << 19;

// Whether rows of `row_elems` uint16 sums with these WTA options go by parts (the sweep class
// must have RowPart too: SweepT::kRowParts).
inline bool RowsGoByParts(size_t row_elems, const WtaOptions& wta, int nd) {
  return row_elems * sizeof(uint16_t) > kRowPartsMinBytes && wta_internal::RowWinnersByParts::Applies(wta, nd);
}

// Sweep row i of problem p (`stride` elements per pixel) adding the stored sums (`state_row`
// uint16, or `packed_row` packed), with the row's plain WTA to left_row / right_row (null: no
// right view). `part`: room for PartPixels(stride) pixels. Same disparities as Row + WtaRowU16.
template <typename SweepT>
void SecondSweepByParts(SweepT* sweep, const sgm_internal::Problem& p, int i, int stride, int dmin,
                        const uint8_t* costs, const uint16_t* state_row, const uint8_t* packed_row, uint16_t* part,
                        wta_internal::RowWinnersByParts* winners, float* left_row, float* right_row) {
  const bool backward = sweep->backward();
  const int step = PartPixels(stride);
  winners->Begin(p.width, p.nd, stride, dmin, right_row != nullptr, !backward);
  for (int j0 = 0; j0 < p.width; j0 += step) {
    const int j1 = std::min(p.width, j0 + step);
    const int x_begin = backward ? p.width - j1 : j0, x_end = backward ? p.width - j0 : j1;
    const typename SweepT::PixelSpan span{j0, j1, x_begin};
    if (packed_row != nullptr) {
      sweep->RowPart(i, span, costs, nullptr, part, stride, {nullptr, packed_row});
    } else {
      sweep->RowPart(i, span, costs, state_row, part, stride);
    }
    winners->Add(part, x_begin, x_end);
  }
  winners->Finish(left_row, right_row);
}

}  // namespace stereo::aggregation::fused_internal
