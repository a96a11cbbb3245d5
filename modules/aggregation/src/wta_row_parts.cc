// wta_internal::RowWinnersByParts (wta_row.h): the plain uint16 WTA of a row from its parts.
//
// The left view's winners depend on a pixel's own costs only, so each part's pixels get theirs
// when the part arrives. The right view's output positions q (chunks of 32, wta_avx512.h) take
// their candidates from up to nd + 31 pixels: each chunk keeps its running minimum and winner
// between parts. Parts in ascending x continue the row-at-once steps exactly (x ascending is k
// ascending, strict improvements only). Parts in descending x bring smaller k than what a chunk
// holds, so a part's winners are found on their own (ascending within the part) and replace the
// held ones where they are at most as large: the first minimum over all candidates either way.
#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#include "wta_row.h"

#ifdef STEREO_SIMD_X86
#include "wta_avx512.h"
#endif

#include <algorithm>
#include <cassert>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation::wta_internal {

#ifdef STEREO_SIMD_X86
namespace {

// The right view's chunks that take candidates from pixels [x_begin, x_end) of `part`.
STEREO_TARGET_AVX512 void AddRightPart(const uint16_t* part, int x_begin, int x_end, int width, int nd,
                                       size_t stride, bool ascending, uint16_t* held_min, uint16_t* held_index) {
  const RightRowConstants v = MakeRightRowConstants(nd);
  const int chunks = (width + nd - 1 + 31) / 32;
  // Chunk c's pixels are [max(0, W - 32 - q0), min(W - 1, W - 2 + nd - q0)], q0 = 32 c.
  const int first = std::max(0, (width - 32 - (x_end - 1) + 31) / 32);
  const int last = std::min(chunks - 1, (width + nd - 2 - x_begin) / 32);
  for (int chunk = first; chunk <= last; ++chunk) {
    const int q0 = 32 * chunk;
    const RightChunk c = RightChunkPixels(width, nd, q0, 32);
    const int from = std::max(c.x_begin, x_begin), to = std::min(c.x_end, x_end - 1);
    if (from > to) continue;
    __m512i vmin = _mm512_loadu_si512(held_min + q0), vidx = _mm512_loadu_si512(held_index + q0);
    if (ascending) {
      RightChunkSteps32(part, x_begin, nd, stride, c, from, to, v, &vmin, &vidx);
    } else {
      __m512i part_min = v.vff, part_index = v.vff;
      RightChunkSteps32(part, x_begin, nd, stride, c, from, to, v, &part_min, &part_index);
      // No candidate in the part leaves it at the maximum, which never replaces a held candidate
      // (< 0xFFFF) and only where nothing is held keeps "none".
      const __mmask32 take = _mm512_cmple_epu16_mask(part_min, vmin);
      vidx = _mm512_mask_mov_epi16(vidx, take, part_index);
      vmin = _mm512_min_epu16(vmin, part_min);
    }
    _mm512_storeu_si512(held_min + q0, vmin);
    _mm512_storeu_si512(held_index + q0, vidx);
  }
}

}  // namespace
#endif

bool RowWinnersByParts::Applies(const WtaOptions& options, int nd) {
#ifdef STEREO_SIMD_X86
  return ActiveSimd() == SimdLevel::kAvx512 && options.uniqueness == 0 && options.subpixel == Subpixel::kNone &&
         nd < kChunkedMaxDisparities;
#else
  (void)options;
  (void)nd;
  return false;
#endif
}

void RowWinnersByParts::Begin(int width, int nd, int stride, int dmin, bool right, bool ascending) {
  width_ = width;
  nd_ = nd;
  stride_ = stride;
  dmin_ = dmin;
  right_ = right;
  ascending_ = ascending;
  if (left_winners_.size() < static_cast<size_t>(width)) left_winners_.resize(width);
  if (right) {
    const size_t entries = static_cast<size_t>((width + nd - 1 + 31) / 32) * 32;
    right_min_.assign(entries, 0xFFFF);
    right_index_.assign(entries, 0xFFFF);  // no strict improvement (yet)
  }
}

void RowWinnersByParts::Add(const uint16_t* part, int x_begin, int x_end) {
#ifdef STEREO_SIMD_X86
  assert(0 <= x_begin && x_begin < x_end && x_end <= width_);
  LeftRowBestU16Avx512(part, width_, nd_, stride_, dmin_, left_winners_.data(), x_begin, x_end, x_begin);
  if (right_) {
    AddRightPart(part, x_begin, x_end, width_, nd_, stride_, ascending_, right_min_.data(), right_index_.data());
  }
#else
  (void)part;
  (void)x_begin;
  (void)x_end;
#endif
}

void RowWinnersByParts::Finish(float* left, float* right) {
#ifdef STEREO_SIMD_X86
  LeftRowPlainU16Avx512(width_, nd_, dmin_, left_winners_.data(), left);
  if (right_ && right != nullptr) {
    RightRowPlainU16Avx512(width_, nd_, dmin_, right_index_.data(), static_cast<int>(right_index_.size()), right);
  }
#else
  (void)left;
  (void)right;
#endif
}

}  // namespace stereo::aggregation::wta_internal

STEREO_IGNORE_GCC105593_END
