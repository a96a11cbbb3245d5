// Iterative region voting (Mei et al. 2011, section 2.4) over cross-based support regions.
//
// The support region of p is the union of the horizontal arms of the pixels on p's vertical arm
// (arms from stereo::support::ComputeCrossArms on the left image). Each iteration reads the
// map left by the previous one (so the result does not depend on the visiting order). For every
// NaN pixel p, the valid pixels of its region whose rounded disparity r = round(d) lies in
// [min_disparity, max_disparity) vote for bin r (others are ignored); S = number of votes,
// H(r) = votes for r, r* = the bin with most votes (ties: lower r). If S > tau_s and
// H(r*) / S > tau_h, p gets the mean of the voters' values in bin r* (= r* for integer maps)
// and, when outliers exist, becomes kConsistent. Stops after `iterations` or when nothing changes.
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/support/cross_arms.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct RegionVotingOptions {
  // Units, ranges and meaning of each field: Schema(). IsValid adds l2 <= l1 (the arms' rule).
  int tau_s = 20;
  float tau_h = 0.4f;
  int iterations = 5;
  // Cross arms of the support region (see stereo/support/cross_arms.h; Mei et al.'s values).
  int l1 = 34, l2 = 17;
  float tau1 = 20.0f, tau2 = 6.0f;
  support::CrossArmOptions ArmOptions() const { return {l1, l2, tau1, tau2}; }
  static OptionsSchema<RegionVotingOptions> Schema() {
    return OptionsSchema<RegionVotingOptions>()
        .Int("tau_s", &RegionVotingOptions::tau_s, "a region needs more than tau_s votes").Min(0)
        .Float("tau_h", &RegionVotingOptions::tau_h, "the winning bin needs more than this fraction of the votes")
        .Min(0)
        .Below(1)
        .Int("iterations", &RegionVotingOptions::iterations, "voting rounds").Range(1, 100)
        .Int("l1", &RegionVotingOptions::l1, "maximum cross arm length in pixels").Range(1, 1000)
        .Int("l2", &RegionVotingOptions::l2, "arm length beyond which tau2 applies, <= l1").Min(0)
        .Float("tau1", &RegionVotingOptions::tau1, "arm colour threshold (max channel difference, 8-bit scale)")
        .Above(0)
        .Float("tau2", &RegionVotingOptions::tau2, "arm colour threshold beyond l2 (8-bit scale)").Above(0);
  }
  bool IsValid(std::string* error) const;
};

// Votes in place. `arms` must match the disparity size; `outliers` may be null or empty.
// Returns the number of pixels filled.
int RegionVoting(const RegionVotingOptions& options, const support::CrossArms& arms,
                 int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers);

// The per-call matrices of RegionVoting (and the stage's cross arms), kept by a stage so that
// consecutive frames reuse their pages (a fresh page costs a zeroing fault on first touch).
struct RegionVotingBuffers {
  static constexpr int kColumnGrain = 16;  // columns per task of the vote
  static constexpr int kBandRows = 64;     // rows per task of the vote (at most 64: see filled_rows)
  // Per task of the vote (band of kBandRows rows, chunk of kColumnGrain columns; band-major):
  // its open holes (y - band start) * kColumnGrain + i (column x_begin + i), in raster order,
  // and bit r of filled_rows set when the last iteration filled a hole of the band's row r.
  std::vector<std::vector<int>> holes_per_task;
  std::vector<uint64_t> filled_rows;
  support::CrossArms arms;
  cv::Mat previous, changed, voters, bins;
  // Per row, runs of equal bins: run_of[x] = the run of column x, run_last[r] = its last column,
  // run_bin[r] = its bin.
  cv::Mat run_of, run_last, run_bin;
};

// The same, with its matrices in *buffers (reused when the sizes match; buffers->arms unused).
int RegionVoting(const RegionVotingOptions& options, const support::CrossArms& arms,
                 int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers,
                 RegionVotingBuffers* buffers);

// Stage "region_voting": reads disparity (and outliers when present), writes both.
class RegionVotingStage : public RegisteredStage<RegionVotingStage, RegionVotingOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "region_voting", StageKind::kRefinement,
      "fills outliers by voting in cross-based support regions (Mei et al.)"};
  explicit RegionVotingStage(const RegionVotingOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  RegionVotingOptions options_;
  // Guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable RegionVotingBuffers buffers_;
};

}  // namespace stereo::refine
