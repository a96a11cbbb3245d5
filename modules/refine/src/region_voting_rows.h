// Private to region_voting.cc: one row's vote tables, built from the row of the previous map
// (region_voting.h). A scalar form and an AVX-512 form (16 columns per instruction, the runs'
// ends by compress stores) with the same contents; region_voting tests compare both with the
// naive reference (simd_scalar.* reruns force the scalar form).
//   bins[x]     the bin round(d) - min_disparity of a voter (round half away from zero, a
//               finite d with the bin in [0, num_bins)), num_bins for every other pixel;
//   voters[x]   the number of voters in columns [0, x), x in [0, width];
//   run_of[x]   the run of column x, runs being maximal spans of equal bins numbered from 0;
//   run_last[r] the last column of run r, run_bin[r] its bin.
#pragma once

namespace stereo::refine::internal {

struct VoteRow {
  int* bins = nullptr;
  int* voters = nullptr;  // width + 1 entries
  int* run_of = nullptr;
  int* run_last = nullptr;
  int* run_bin = nullptr;
};

// Both return whether every voter's value is an integer (then it equals its bin's disparity).
bool BuildVoteRowScalar(const float* row, int width, int min_disparity, int num_bins, const VoteRow& out);
// Call only when ActiveSimd() is avx512 and VoteRowAvx512Fits(min_disparity, num_bins).
bool BuildVoteRowAvx512(const float* row, int width, int min_disparity, int num_bins, const VoteRow& out);
// The change sums of a row the last vote filled, with the row's copy renewed: changed[x + 1] =
// the number of columns in [0, x] NaN (invalid) in `previous` and valid in `now`, changed[0] = 0;
// then previous[x] = now[x]. The scalar form is in region_voting.cc; call only when
// ActiveSimd() is avx512.
void ChangedRowAvx512(const float* now, int width, float* previous, int* changed);
// Whether this build carries the AVX-512 form and the range's ends are exact in float (the
// vector form compares rounded values with them in float, the scalar one in double).
bool VoteRowAvx512Fits(int min_disparity, int num_bins);

}  // namespace stereo::refine::internal
