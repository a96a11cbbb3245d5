// The row tables of region voting (region_voting_rows.h), scalar and AVX-512.
#include "region_voting_rows.h"

#include "refine_util.h"

#include <cmath>
#include <cstdint>
#include <limits>

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include "round_half_away_avx512.h"

STEREO_IGNORE_GCC105593_BEGIN
#endif

namespace stereo::refine::internal {
namespace {

constexpr int kFloatExact = 1 << 24;  // integers up to this magnitude are exact in float

}  // namespace

bool BuildVoteRowScalar(const float* row, int width, int min_disparity, int num_bins, const VoteRow& out) {
  // Branch-free (whether a pixel votes, and where runs end, follow the data): bitwise operators
  // on the tests and selects instead of jumps; the running sums in locals (a store reloaded at
  // once would chain every column through store forwarding).
  bool integral = true;
  int voters = 0;
  out.voters[0] = 0;
  for (int x = 0; x < width; ++x) {
    const float rounded = RoundHalfAway(row[x]);
    const double bin = static_cast<double>(rounded) - min_disparity;
    // NaN and infinities fail one of the two (DisparityMap::IsValid is isfinite).
    const bool valid = (bin >= 0.0) & (bin < num_bins);
    out.bins[x] = valid ? static_cast<int>(bin) : num_bins;
    voters += static_cast<int>(valid);
    out.voters[x + 1] = voters;
    integral &= !valid | (row[x] == rounded);
  }
  // A new run starts where the bin changes; every column extends the current run (stored
  // unconditionally, so no branch).
  int r = 0, previous_bin = out.bins[0];
  for (int x = 0; x < width; ++x) {
    const int b = out.bins[x];
    r += static_cast<int>(b != previous_bin);
    previous_bin = b;
    out.run_of[x] = r;
    out.run_last[r] = x;
    out.run_bin[r] = b;
  }
  return integral;
}

#ifdef STEREO_SIMD_X86
namespace {

// Inclusive prefix sums of 16 int32 lanes (lane i: v[0] + ... + v[i]).
STEREO_TARGET_AVX512 inline __m512i PrefixSum16(__m512i v) {
  const __m512i zero = _mm512_setzero_si512();
  v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, zero, 15));  // lanes shifted up by 1, zeros in
  v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, zero, 14));
  v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, zero, 12));
  return _mm512_add_epi32(v, _mm512_alignr_epi32(v, zero, 8));
}

}  // namespace

STEREO_TARGET_AVX512 bool BuildVoteRowAvx512(const float* row, int width, int min_disparity, int num_bins,
                                             const VoteRow& out) {
  const __m512 lowest = _mm512_set1_ps(static_cast<float>(min_disparity));
  const __m512 beyond = _mm512_set1_ps(static_cast<float>(min_disparity + num_bins));
  const __m512i vmin = _mm512_set1_epi32(min_disparity);
  const __m512i none = _mm512_set1_epi32(num_bins);
  const __m512i ones = _mm512_set1_epi32(1);
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  __mmask16 not_integral = 0;
  int voters = 0;
  out.voters[0] = 0;
  // Bins and voter sums.
  for (int x = 0; x < width; x += 16) {
    const __mmask16 lanes = simd::FirstLanes16(width - x);
    const __m512 v = _mm512_maskz_loadu_ps(lanes, row + x);
    const __m512 rounded = RoundHalfAwayAvx512(v);
    // rounded is an integer (or NaN / infinite): compared with the range's exact float ends as
    // the scalar form compares rounded - min_disparity with [0, num_bins) in double.
    const __mmask16 valid = lanes & _mm512_cmp_ps_mask(rounded, lowest, _CMP_GE_OQ) &
                            _mm512_cmp_ps_mask(rounded, beyond, _CMP_LT_OQ);
    const __m512i bin = _mm512_mask_sub_epi32(none, valid, _mm512_cvttps_epi32(rounded), vmin);
    _mm512_mask_storeu_epi32(out.bins + x, lanes, bin);
    const __m512i sums = _mm512_add_epi32(_mm512_set1_epi32(voters), PrefixSum16(_mm512_maskz_mov_epi32(valid, ones)));
    _mm512_mask_storeu_epi32(out.voters + x + 1, lanes, sums);
    voters += __builtin_popcount(valid);
    not_integral |= _mm512_mask_cmp_ps_mask(valid, v, rounded, _CMP_NEQ_UQ);
  }
  // Runs: a run starts at x > 0 where bins[x] != bins[x - 1] and ends at x < width - 1 where
  // bins[x] != bins[x + 1] (and at width - 1); the ends' columns and bins are compress-stored in
  // run order.
  int runs_before = -1;  // the run of the column before the block
  int* last = out.run_last;
  int* run_bin = out.run_bin;
  __m512i previous_block = _mm512_set1_epi32(-1);  // column -1: a bin no column holds
  for (int x = 0; x < width; x += 16) {
    const __mmask16 lanes = simd::FirstLanes16(width - x);
    const __m512i b = _mm512_maskz_loadu_epi32(lanes, out.bins + x);
    // Neighbours x - 1 (lanes shifted up by one, the previous block's last lane first) and
    // x + 1 (beyond the row: -1, so the last column ends its run).
    const __m512i prev = _mm512_alignr_epi32(b, previous_block, 15);
    const __m512i after = _mm512_mask_loadu_epi32(_mm512_set1_epi32(-1), simd::FirstLanes16(width - 1 - x), out.bins + x + 1);
    previous_block = b;
    const __mmask16 starts = lanes & _mm512_cmpneq_epi32_mask(b, prev);
    const __mmask16 ends = lanes & _mm512_cmpneq_epi32_mask(b, after);
    const __m512i of = _mm512_add_epi32(_mm512_set1_epi32(runs_before), PrefixSum16(_mm512_maskz_mov_epi32(starts, ones)));
    _mm512_mask_storeu_epi32(out.run_of + x, lanes, of);
    runs_before += __builtin_popcount(starts);
    _mm512_mask_compressstoreu_epi32(last, ends, _mm512_add_epi32(_mm512_set1_epi32(x), lane));
    _mm512_mask_compressstoreu_epi32(run_bin, ends, b);
    last += __builtin_popcount(ends);
    run_bin += __builtin_popcount(ends);
  }
  return not_integral == 0;
}

STEREO_TARGET_AVX512 void ChangedRowAvx512(const float* now, int width, float* previous, int* changed) {
  const __m512 infinity = _mm512_set1_ps(std::numeric_limits<float>::infinity());
  const __m512i ones = _mm512_set1_epi32(1);
  int so_far = 0;
  changed[0] = 0;
  for (int x = 0; x < width; x += 16) {
    const __mmask16 lanes = simd::FirstLanes16(width - x);
    const __m512 before = _mm512_maskz_loadu_ps(lanes, previous + x);
    const __m512 after = _mm512_maskz_loadu_ps(lanes, now + x);
    // Finite (DisparityMap::IsValid): |v| < infinity, ordered (NaN fails).
    const __mmask16 was = _mm512_cmp_ps_mask(_mm512_abs_ps(before), infinity, _CMP_LT_OQ);
    const __mmask16 is = _mm512_cmp_ps_mask(_mm512_abs_ps(after), infinity, _CMP_LT_OQ);
    const __mmask16 filled = lanes & is & static_cast<__mmask16>(~was);
    const __m512i sums = _mm512_add_epi32(_mm512_set1_epi32(so_far), PrefixSum16(_mm512_maskz_mov_epi32(filled, ones)));
    _mm512_mask_storeu_epi32(changed + x + 1, lanes, sums);
    so_far += __builtin_popcount(filled);
    _mm512_mask_storeu_ps(previous + x, lanes, after);
  }
}

bool VoteRowAvx512Fits(int min_disparity, int num_bins) {
  const long long hi = static_cast<long long>(min_disparity) + num_bins;
  return min_disparity >= -kFloatExact && hi <= kFloatExact;
}

#else

bool BuildVoteRowAvx512(const float* row, int width, int min_disparity, int num_bins, const VoteRow& out) {
  return BuildVoteRowScalar(row, width, min_disparity, num_bins, out);
}
void ChangedRowAvx512(const float*, int, float*, int*) {}
bool VoteRowAvx512Fits(int, int) { return false; }

#endif  // STEREO_SIMD_X86

}  // namespace stereo::refine::internal

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_END
#endif
