// The fused census > sgm > wta kernel (fused.h): census descriptors once, then the two SGM
// sweeps of sgm_sweep8.h over Hamming rows computed on the fly, the first sweep at a row leaving
// its sums in the state buffer (10-bit packed, sgm_packed_state.h, for 4 and 8 paths), the second
// adding its own into a row buffer and running the WTA row code of wta.cc on it (rows of sums
// too large to stay in L2, plain WTA: part by part instead, fused_row_parts.h).
#include "stereo/aggregation/fused.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <optional>
#include <vector>

#include <unistd.h>

#include "fused_bounded.h"
#include "fused_census_blocks.h"
#include "fused_row_parts.h"
#include "sgm_internal.h"
#include "sgm_packed_state.h"
#include "sgm_sweep8.h"
#include "sgm_sweep8_avx512.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/simd.h"
#include "wta_row.h"

namespace stereo::aggregation {

using namespace sgm_internal;

namespace {

[[maybe_unused]] uint32_t CensusBits(const census::CensusOptions& o) {
  return static_cast<uint32_t>(o.window_w * o.window_h - 1);
}

}  // namespace

bool FusedCensusSgmWtaApplies(const census::CensusOptions& census, const SgmOptions& sgm,
                              int num_disparities) {
#ifdef STEREO_SIMD_X86
  if (static_cast<int>(ActiveSimd()) < static_cast<int>(SimdLevel::kAvx2)) return false;
  std::string error;
  if (!census.IsValid(&error) || !sgm.IsValid(&error)) return false;
  const double p2 = std::nearbyint(static_cast<double>(sgm.p2));
  return num_disparities >= 1 && num_disparities <= 1024 && CensusBits(census) + p2 <= 255.0;
#else
  (void)census, (void)sgm, (void)num_disparities;
  return false;
#endif
}

double FusedDramBytes(int width, int height, int num_disparities, int num_paths) {
  return (num_paths <= 8 ? 2.5 : 4.0) * width * height * num_disparities;
}

double StagedDramBytes(int width, int height, int num_disparities) {
  return 11.0 * width * height * num_disparities;
}

// What one sweep of the one-pass kernel works in, kept from frame to frame: fresh pages cost a
// fault each on first touch (~15 us per 4 KiB page on a VM), and a KITTI D = 128 sweep's rows
// alone are ~120 pages.
struct FusedSweepBuffers {
  fused_internal::GrowingBuffer costs, total;  // one Hamming row (uint8), one summed row (uint16)
  std::vector<uint64_t> hamming_scratch;
  wta_internal::RowScratch wta_scratch;
  wta_internal::RowWinnersByParts winners;  // the second sweep's WTA by parts (SecondSweepByParts)
  std::vector<unsigned char> rows_scratch;
};

struct FusedCensusSgmWtaStage::Buffers {
  std::mutex mutex;
  census::CensusDescriptors left, right;
  cv::Mat left_gray, right_gray;  // CensusBlocks' conversions (kept: no new pages per frame)
  fused_internal::GrowingBuffer state;
  fused_internal::BoundedBuffers bounded;
  FusedSweepBuffers sweeps[2];  // the forward and the backward sweep's
  // The last maps handed out, taken again once the frames that held them have let go (a new
  // map is ~450 fresh pages at KITTI size, each a fault on first touch).
  cv::Mat left_map, right_map;
};

FusedCensusSgmWtaStage::FusedCensusSgmWtaStage(const census::CensusCostStage* census,
                                               const SgmStage* sgm, const WtaStage* wta,
                                               std::unique_ptr<const FusedRowStage> rows)
    : census_(census), sgm_(sgm), wta_(wta), rows_(std::move(rows)),
      name_("census>sgm>wta" + (rows_ ? ">" + std::string(rows_->stage().name()) : std::string())),
      buffers_(std::make_unique<Buffers>()) {}

FusedCensusSgmWtaStage::~FusedCensusSgmWtaStage() = default;

#ifdef STEREO_SIMD_X86
namespace {

struct FusedRun {
  const Problem* p;
  const census::CensusDescriptors* left;
  const census::CensusDescriptors* right;
  int dmin;
  int stride;  // elements per pixel in the cost, uint16 state and sum rows: D rounded up to 32 (aligned)
  const WtaOptions* wta;
  uint16_t* state;        // the first sweep's sums as uint16, or null when packed
  uint8_t* packed_state;  // the same in 10 bits (sgm_packed_state.h), or null
  size_t packed_row_bytes;
  std::vector<std::mutex>* locks;
  std::vector<uint8_t>* done;
  DisparityMap* disparity;
  DisparityMap* disparity_right;  // null unless wta(right=true)
  const FusedRowStage* rows;      // run on each row after its WTA, or null
  StereoFrame* frame;             // what `rows` works on
  fused_internal::CensusBlocks* census;  // left / right transformed as the sweeps reach their rows
  FusedSweepBuffers* sweeps;             // [0] the forward sweep's, [1] the backward one's
};

template <typename SweepT>
void FusedSweep(const FusedRun& run, bool backward) {
  const Problem& p = *run.p;
  SweepT sweep(p, backward, CostRows::kJustComputed);  // each row's Hamming costs, computed just before it
  const size_t row_elems = static_cast<size_t>(p.width) * run.stride;
  FusedSweepBuffers& buffers = run.sweeps[backward ? 1 : 0];
  uint8_t* costs = buffers.costs.Get(row_elems + 64);
  std::memset(costs, 0, row_elems + 64);  // lanes past nd as a new zeroed row had them (never read as costs)
  std::vector<uint64_t>& scratch = buffers.hamming_scratch;
  uint16_t* total = reinterpret_cast<uint16_t*>(buffers.total.Get((row_elems + 32) * sizeof(uint16_t)));
  wta_internal::RowScratch& wta_scratch = buffers.wta_scratch;
  std::vector<unsigned char>& rows_scratch = buffers.rows_scratch;
  const bool stream = run.stride % 32 == 0;
  const bool by_parts = SweepT::kRowParts && fused_internal::RowsGoByParts(row_elems, *run.wta, p.nd);
  for (int i = 0; i < p.height; ++i) {
    if (i > 0) RowSwept(p);
    const int y = backward ? p.height - 1 - i : i;
    run.census->Ensure(y);
    census::HammingCostRow(*run.left, *run.right, y, run.dmin, p.nd, costs, &scratch, run.stride);
    uint16_t* state_row = run.state ? run.state + y * row_elems : nullptr;
    uint8_t* packed_row = run.packed_state ? run.packed_state + y * run.packed_row_bytes : nullptr;
    std::lock_guard<std::mutex> lock((*run.locks)[y]);
    const bool second = (*run.done)[y] != 0;
    (*run.done)[y] = 1;
    if (!second) {
      if (packed_row != nullptr) {
        sweep.Row(i, costs, nullptr, total, false, run.stride, {packed_row, nullptr});
      } else {
        sweep.Row(i, costs, nullptr, state_row, stream, run.stride);
      }
      _mm_sfence();  // streamed stores visible before the other sweep takes the lock
      continue;
    }
    float* left_row = run.disparity->values.ptr<float>(y);
    float* right_row = run.disparity_right ? run.disparity_right->values.ptr<float>(y) : nullptr;
    if constexpr (SweepT::kRowParts) {
      if (by_parts) {
        fused_internal::SecondSweepByParts(&sweep, p, i, run.stride, run.dmin, costs, state_row, packed_row, total,
                                           &buffers.winners, left_row, right_row);
        if (run.rows != nullptr) run.rows->Row(run.frame, y, &rows_scratch);
        continue;
      }
    }
    if (packed_row != nullptr) {
      sweep.Row(i, costs, nullptr, total, false, run.stride, {nullptr, packed_row});
    } else {
      sweep.Row(i, costs, state_row, total, false, run.stride);
    }
    wta_internal::WtaRowU16(total, p.width, p.nd, run.stride, run.dmin, *run.wta, left_row, right_row, &wta_scratch);
    if (run.rows != nullptr) run.rows->Row(run.frame, y, &rows_scratch);
  }
  RowSwept(p);
}

template <int kDirs, bool kAdaptive>
void FusedSweepWidth(const FusedRun& run, bool backward) {
#ifdef STEREO_SGM_AVX512
  if (UseSweep8x64(*run.p)) {
    FusedSweep<Sweep8x64<kDirs, kAdaptive>>(run, backward);
    return;
  }
#endif
  FusedSweep<Sweep8<kDirs, kAdaptive>>(run, backward);
}

template <bool kAdaptive>
void FusedSweepDirs(const FusedRun& run, bool backward) {
  switch (run.p->dirs.size()) {
    case 2: FusedSweepWidth<2, kAdaptive>(run, backward); break;
    case 4: FusedSweepWidth<4, kAdaptive>(run, backward); break;
    default: FusedSweepWidth<8, kAdaptive>(run, backward); break;
  }
}

// Shaped, not filled: the WTA rows write every pixel of both maps (a NaN fill of a new map was
// ~0.1 ms per map on the main thread before the sweeps). A map the frame does not have yet is
// `cached` (the last one handed out) when nothing but the cache holds that any more, so a run
// of frames writes the same pages; else a new one, cached in turn.
DisparityMap* PrepareMap(int width, int height, cv::Mat* cached, DisparityMap* map) {
  const auto shaped = [&](const cv::Mat& m) { return m.rows == height && m.cols == width && m.type() == CV_32FC1; };
  if (!shaped(map->values)) {
    if (cached->u != nullptr && cached->u->refcount == 1 && shaped(*cached) && cached->isContinuous()) {
      map->values = *cached;
    } else {
      map->values.create(height, width, CV_32FC1);
      *cached = map->values;
    }
  }
  map->confidence.release();
  return map;
}

}  // namespace
#endif

#ifdef STEREO_SIMD_X86
namespace {

size_t PhysicalMemoryBytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page > 0 ? static_cast<size_t>(pages) * static_cast<size_t>(page) : 0;
}

// The bounded-memory plan a frame needs (fused_bounded.h), or none when the one-pass kernel's
// `one_pass_bytes` fit: within context's budget, or (no budget) within half the physical memory.
std::optional<fused_internal::BoundedPlan> ChooseBounded(const Context& context, const Problem& p, int stride,
                                                         bool packed, size_t one_pass_bytes, size_t descriptor_bytes) {
  const size_t budget = context.max_memory_bytes;
  const size_t ram = PhysicalMemoryBytes();
  if (budget > 0 ? one_pass_bytes <= budget : (ram == 0 || one_pass_bytes <= ram / 2)) return std::nullopt;
  // Under a budget: the tallest blocks that fit (fewest checkpoints); else the smallest plan.
  const size_t for_plan = budget == 0 ? 0 : budget > descriptor_bytes ? budget - descriptor_bytes : 1;
  return fused_internal::PlanBounded(p, stride, packed, for_plan);
}

// The problem PlanBounded needs (sizes and directions) without an image.
Problem PlanningProblem(const SgmOptions& sgm, int width, int height, int nd) {
  Problem p;
  p.width = width;
  p.height = height;
  p.nd = nd;
  p.dirs = ForwardDirections(sgm.num_paths);
  return p;
}

// The one-pass kernel's first-sweep state for a width x height x nd frame: 10 bits per value
// where the sums always fit (4 and 8 paths), else uint16, plus the two views' descriptors.
struct OnePassSizes {
  bool packed = false;
  size_t packed_row_bytes = 0, state_bytes = 0, descriptor_bytes = 0;
};

size_t DescriptorBytes(const census::CensusOptions& co, size_t pixels) {
  return 2 * pixels * sizeof(uint64_t) * ((CensusBits(co) + 63) / 64);
}

OnePassSizes OnePassSizesOf(const census::CensusOptions& co, const SgmOptions& so, int width, int height, int nd) {
  const size_t pixels = static_cast<size_t>(width) * height;
  const int stride = (nd + 31) / 32 * 32;
  const uint32_t max_path_cost = CensusBits(co) + static_cast<uint32_t>(std::nearbyint(static_cast<double>(so.p2)));
  OnePassSizes sizes;
  sizes.packed = PackedStateFits(so.num_paths / 2, max_path_cost);
  sizes.packed_row_bytes = PackedStateBytes(width, nd);
  sizes.state_bytes = sizes.packed ? sizes.packed_row_bytes * height : pixels * stride * 2;
  sizes.descriptor_bytes = DescriptorBytes(co, pixels);
  return sizes;
}

}  // namespace
#endif

int FusedBlockRows(const Context& context, const census::CensusOptions& census, const SgmOptions& sgm, int width,
                   int height, int num_disparities) {
#ifdef STEREO_SIMD_X86
  if (!FusedCensusSgmWtaApplies(census, sgm, num_disparities) || width < 1 || height < 1) return 0;
  const int stride = (num_disparities + 31) / 32 * 32;
  const OnePassSizes sizes = OnePassSizesOf(census, sgm, width, height, num_disparities);
  const auto plan = ChooseBounded(context, PlanningProblem(sgm, width, height, num_disparities), stride, sizes.packed,
                                  sizes.state_bytes + sizes.descriptor_bytes, sizes.descriptor_bytes);
  return plan ? plan->block_rows : 0;
#else
  (void)context, (void)census, (void)sgm, (void)width, (void)height, (void)num_disparities;
  return 0;
#endif
}

void FusedCensusSgmWtaStage::Run(const Context& context, StereoFrame* frame) const {
#ifdef STEREO_SIMD_X86
  const census::CensusOptions& co = census_->options();
  const SgmOptions& so = sgm_->options();
  const WtaOptions& wo = wta_->options();
  const int nd = frame->num_disparities();
  if (FusedCensusSgmWtaApplies(co, so, nd)) {
    ThrowIfInvalid(wo, "wta");
    ValidateFrame(*frame);
    const int width = frame->left.width(), height = frame->left.height();
    std::lock_guard<std::mutex> guard(buffers_->mutex);
    const int stride = (nd + 31) / 32 * 32;
    const OnePassSizes sizes = OnePassSizesOf(co, so, width, height, nd);
    const bool packed = sizes.packed;
    const size_t state_bytes = sizes.state_bytes, descriptor_bytes = sizes.descriptor_bytes;
    Problem p;
    BuildProblem(so, width, height, nd, 1.0f, frame->left, &p);
    const std::optional<fused_internal::BoundedPlan> bounded =
        ChooseBounded(context, p, stride, packed, state_bytes + descriptor_bytes, descriptor_bytes);
    const std::string size = std::to_string(width) + "x" + std::to_string(height) + "x" + std::to_string(nd);
    if (bounded) {
      CheckMemoryBudget(context, bounded->bytes + descriptor_bytes,
                        "fused census>sgm>wta " + size + " in blocks of " + std::to_string(bounded->block_rows) +
                            " rows (checkpointed sweeps) plus descriptors");
    } else {
      CheckMemoryBudget(context, state_bytes + descriptor_bytes,
                        "fused census>sgm>wta state " + size + (packed ? " in 10 bits" : " uint16") +
                            " plus descriptors");
    }
    // The gray views too are converted by the census blocks, inside the sweeps (fused_census_blocks.h).
    fused_internal::CensusBlocks census_blocks(frame->left.pixels, frame->right.pixels, &buffers_->left_gray,
                                               &buffers_->right_gray, co.window_w, co.window_h, &buffers_->left,
                                               &buffers_->right);
    census::ShapeCensusDescriptors(context, census_blocks.left_gray(), co.window_w, co.window_h, &buffers_->left);
    census::ShapeCensusDescriptors(context, census_blocks.right_gray(), co.window_w, co.window_h, &buffers_->right);
    p.cmax = static_cast<uint32_t>(buffers_->left.num_bits);  // the census volume's cost bound
    DisparityMap* left_map = PrepareMap(width, height, &buffers_->left_map, &frame->disparity);
    DisparityMap* right_map =
        wo.right ? PrepareMap(width, height, &buffers_->right_map, &frame->disparity_right) : nullptr;
    if (bounded) {
      census_blocks.EnsureAll();
      ProgressCounter progress(context, fused_internal::BoundedRowsSwept(p, *bounded));
      p.progress = &progress;
      fused_internal::RunBounded({&p, &buffers_->left, &buffers_->right, frame->min_disparity, stride, &wo, left_map,
                                  right_map},
                                 *bounded, &buffers_->bounded);
      progress.Finish();
      if (rows_) rows_->stage().Run(context, frame);  // after the blocks, as its own pass
      return;
    }
    ProgressCounter progress(context, 2 * static_cast<int64_t>(height));  // rows of both sweeps
    p.progress = &progress;
    std::vector<std::mutex> locks(height);
    std::vector<uint8_t> done(height, 0);
    if (rows_) rows_->Begin(frame);
    FusedRun run{&p, &buffers_->left, &buffers_->right, frame->min_disparity, stride, &wo,
                 nullptr, nullptr, sizes.packed_row_bytes, &locks, &done, left_map, right_map,
                 rows_.get(), frame, &census_blocks, buffers_->sweeps};
    uint8_t* state = buffers_->state.Get(state_bytes);
    if (packed) {
      run.packed_state = state;
    } else {
      run.state = reinterpret_cast<uint16_t*>(state);
    }
    ParallelFor(0, 2, 1, [&](int b, int e) {
      for (int s = b; s < e; ++s) {
        if (p.adaptive) {
          FusedSweepDirs<true>(run, s == 1);
        } else {
          FusedSweepDirs<false>(run, s == 1);
        }
      }
    });
    progress.Finish();
    if (rows_) rows_->End(frame);
    return;
  }
#endif
  // The staged chain, for what the kernel does not cover.
  census_->Run(context, frame);
  sgm_->Run(context, frame);
  wta_->Run(context, frame);
  if (rows_) rows_->stage().Run(context, frame);
}

std::unique_ptr<Stage> MakeFusedCensusSgmWta(const std::vector<const Stage*>& stages,
                                             std::unique_ptr<const FusedRowStage> rows) {
  if (stages.size() < 3) return nullptr;
  const auto* census = dynamic_cast<const census::CensusCostStage*>(stages[0]);
  const auto* sgm = dynamic_cast<const SgmStage*>(stages[1]);
  const auto* wta = dynamic_cast<const WtaStage*>(stages[2]);
  if (census == nullptr || sgm == nullptr || wta == nullptr) return nullptr;
  // Options the kernel never covers keep the chain staged (visible in the timings).
  if (!FusedCensusSgmWtaApplies(census->options(), sgm->options(), 1)) return nullptr;
  // A row stage reads the right view (lr_check): without it the staged stage reports that.
  if (rows != nullptr && !wta->options().right) return nullptr;
  return std::make_unique<FusedCensusSgmWtaStage>(census, sgm, wta, std::move(rows));
}

void RegisterFusedKernels(FusionRegistry* registry) {
  FusedKernel kernel;
  kernel.stages = {"census", "sgm", "wta"};
  kernel.drops = kFieldCost;
  kernel.make = [](const std::vector<const Stage*>& stages) { return MakeFusedCensusSgmWta(stages); };
  registry->Add(std::move(kernel));
}

}  // namespace stereo::aggregation
