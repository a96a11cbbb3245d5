// AVX2 SGM sweeps for 8-bit path costs on volumes: used when Cmax + P2 <= 255 (sgm.h), e.g.
// census with any P2 up to 193. The recursion itself is Sweep8 (sgm_sweep8.h); this file feeds
// it the rows of the input volume and lets the sweep that reaches an output row second add to
// the first one's sums, like the 16-bit sweeps (sgm_avx2.cc).
#include <mutex>
#include <vector>

#include "sgm_internal.h"
#include "sgm_sweep8.h"
#include "sgm_sweep8_avx512.h"
#include "stereo/core/simd.h"
#include "stereo/base/parallel.h"

namespace stereo::aggregation::sgm_internal {

#ifdef STEREO_SIMD_X86
namespace {

template <typename SweepT>
void VolumeSweep8(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
                  std::vector<uint8_t>* done) {
  SweepT sweep(p, backward);
  // Whole rows are streamed on the first visit when D % 32 == 0 (aligned: 64-byte aligned volume).
  const bool aligned = p.nd % 32 == 0;
  const size_t in_row = static_cast<size_t>(p.width) * p.nd;
  const uint8_t* in = static_cast<const uint8_t*>(p.in->raw());
  uint16_t* sums = static_cast<uint16_t*>(out->raw());
  for (int i = 0; i < p.height; ++i) {
    if (i > 0) RowSwept(p);
    const int y = backward ? p.height - 1 - i : i;
    std::lock_guard<std::mutex> lock((*locks)[y]);
    const bool add = (*done)[y] != 0;
    (*done)[y] = 1;
    struct Fence { ~Fence() { _mm_sfence(); } } fence;  // streamed stores before the unlock
    uint16_t* dst = sums + y * in_row;
    sweep.Row(i, in + y * in_row, add ? dst : nullptr, dst, !add && aligned, p.nd);
  }
  RowSwept(p);
}

template <int kDirs, bool kAdaptive>
void RunSweep8Dirs(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
                   std::vector<uint8_t>* done) {
#ifdef STEREO_SGM_AVX512
  if (UseSweep8x64(p)) {
    VolumeSweep8<Sweep8x64<kDirs, kAdaptive>>(p, backward, out, locks, done);
    return;
  }
#endif
  VolumeSweep8<Sweep8<kDirs, kAdaptive>>(p, backward, out, locks, done);
}

template <bool kAdaptive>
void RunSweep8(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
               std::vector<uint8_t>* done) {
  switch (p.dirs.size()) {
    case 2: RunSweep8Dirs<2, kAdaptive>(p, backward, out, locks, done); break;
    case 4: RunSweep8Dirs<4, kAdaptive>(p, backward, out, locks, done); break;
    default: RunSweep8Dirs<8, kAdaptive>(p, backward, out, locks, done); break;
  }
}

}  // namespace

bool RunFusedSweeps8(const Problem& p, CostVolume* out) {
  if (p.in->type() != CostType::kU8 || out->type() != CostType::kU16 || !Sweep8Applies(p)) {
    return false;
  }
  std::vector<std::mutex> locks(p.height);
  std::vector<uint8_t> done(p.height, 0);
  ParallelFor(0, 2, 1, [&](int b, int e) {
    for (int s = b; s < e; ++s) {
      if (p.adaptive) {
        RunSweep8<true>(p, s == 1, out, &locks, &done);
      } else {
        RunSweep8<false>(p, s == 1, out, &locks, &done);
      }
    }
  });
  return true;
}
#else
bool RunFusedSweeps8(const Problem&, CostVolume*) { return false; }
#endif

}  // namespace stereo::aggregation::sgm_internal
