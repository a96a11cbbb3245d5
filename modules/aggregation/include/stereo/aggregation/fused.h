// Fused kernels of the classical chain, registered with the Pipeline (stereo/core/fusion.h).
//
// census > sgm > wta: one pass that gives the staged chain's disparities (left and, with
// wta(right=true), right view; every uniqueness and subpixel mode) bit for bit, without the
// census or SGM volumes:
//   - both SGM sweeps (forward and mirrored half of the directions, concurrently on two workers
//     like AggregateSgm) compute each row's census costs on the fly from the bit-packed
//     descriptors (census::HammingCostRow), so the H x W x D uint8 cost volume never exists;
//   - path costs are 8-bit (the kernel applies when Cmax + P2 <= 255, Cmax = the descriptor
//     length: census 9x7 takes any p2 <= 193);
//   - the sweep that reaches a row first leaves its direction sums (H x W x D: the only
//     full-size state, written once and read once, streamed past the cache); the second adds its
//     own and runs WTA on that row while it is in cache. With 4 or 8 paths the sums are < 1024
//     and the state keeps them losslessly in 10 bits (1.25 bytes per value); 16 paths: uint16.
//   - the census descriptors of both views are transformed in blocks of rows by the sweep that
//     reaches a block first (no whole-image pass before the sweeps);
//   - followed by lr_check (census > sgm > wta(right=true) > lr_check, registered by
//     stereo::stages), the check of each row runs right after that row's WTA (FusedRowStage).
// DRAM traffic per frame is then about 2.5 * W * H * D bytes (the state written and read) against
// about 11 * W * H * D for the staged chain (StagedDramBytes below).
// Where the kernel does not apply (p2 too large, more than 1024 disparities, a CPU without AVX2
// or STEREO_SIMD=scalar) the fused stage runs the three stages one after another, so results and
// errors never depend on it.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "stereo/aggregation/sgm.h"
#include "stereo/aggregation/wta.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/fusion.h"

namespace stereo::aggregation {

// Whether the one-pass kernel runs for these options and this frame (else: the staged fallback).
bool FusedCensusSgmWtaApplies(const census::CensusOptions& census, const SgmOptions& sgm,
                              int num_disparities);

// Estimated DRAM bytes per frame of a W x H x D census > sgm > wta run, fused and staged: the
// full-size buffers each writes and reads (images, descriptors and row buffers that stay in cache
// are ignored): fused 2 * 1.25WHD (10-bit state written, read; 2 * 2WHD for 16 paths' uint16
// state); staged WHD * (1 + 2) for the uint8
// census volume (written, read by both sweeps) plus 2WHD * 4 for the uint16 SGM volume (written
// by the first sweep, read and written by the second, read by WTA).
double FusedDramBytes(int width, int height, int num_disparities, int num_paths = 8);
double StagedDramBytes(int width, int height, int num_disparities);

// Bounded memory: where the one-pass state (plus the descriptors) would exceed
// Context::max_memory_bytes, or half the physical memory when no budget is set, the kernel runs
// checkpointed sweeps over blocks of rows instead (modules/aggregation/src/fused_bounded.h): the
// same disparities bit for bit in memory that does not grow with the height (a checkpoint of
// 3 W D bytes per block plus two blocks of 2 B W D bytes of sums), for a second run of the
// blocks away from the middle row. FusedBlockRows gives the block height it would use for a
// frame, 0 for one pass.
int FusedBlockRows(const Context& context, const census::CensusOptions& census, const SgmOptions& sgm, int width,
                   int height, int num_disparities);

// A stage after wta whose every output row depends on the same row of the two disparity maps
// alone (lr_check), which the fused kernel runs on each row right after that row's WTA, in the
// same parallel region and while the row is in cache, instead of as a pass of its own. Begin once
// both maps are shaped (throws as the stage's Run would), Row once per row from any thread
// (`scratch` belongs to the calling thread), End after the last row; together exactly the
// stage's Run. Implemented where both modules are known (stereo::stages, builtin.cc).
class FusedRowStage {
 public:
  virtual ~FusedRowStage() = default;
  virtual const Stage& stage() const = 0;  // the staged form, where the kernel falls back
  virtual void Begin(StereoFrame* frame) const = 0;
  virtual void Row(StereoFrame* frame, int y, std::vector<unsigned char>* scratch) const = 0;
  virtual void End(StereoFrame* frame) const = 0;
};

// census > sgm > wta as one stage (see above), optionally followed by a FusedRowStage (wta must
// then have right = true); the stages stay owned by the pipeline.
class FusedCensusSgmWtaStage : public Stage {
 public:
  FusedCensusSgmWtaStage(const census::CensusCostStage* census, const SgmStage* sgm, const WtaStage* wta,
                         std::unique_ptr<const FusedRowStage> rows = nullptr);
  ~FusedCensusSgmWtaStage() override;
  std::string_view name() const override { return name_; }
  StageKind kind() const override { return StageKind::kOptimization; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return wta_->outputs() | (rows_ ? rows_->stage().outputs() : FieldSet{0}); }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  struct Buffers;
  const census::CensusCostStage* census_;
  const SgmStage* sgm_;
  const WtaStage* wta_;
  std::unique_ptr<const FusedRowStage> rows_;
  std::string name_;                  // the stages' names joined by '>'
  std::unique_ptr<Buffers> buffers_;  // reused across frames, guarded by its mutex
};

// The fused stage for the pipeline stages census, sgm, wta (FusedKernel::make's argument), with
// `rows` after them, or nullptr where the kernel never applies to their options (also where rows
// is given and wta does not compute the right view).
std::unique_ptr<Stage> MakeFusedCensusSgmWta(const std::vector<const Stage*>& stages,
                                             std::unique_ptr<const FusedRowStage> rows = nullptr);

// Adds census > sgm > wta to `registry`.
void RegisterFusedKernels(FusionRegistry* registry);

}  // namespace stereo::aggregation
