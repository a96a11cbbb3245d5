// Hamming-distance cost volume from bit-packed Census descriptors.
#include <cstdint>
#include <string>
#include <vector>

#include "cost_common.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

namespace stereo::census {
namespace {

inline uint8_t Popcount(uint64_t v) { return static_cast<uint8_t>(__builtin_popcountll(v)); }

// One row: right descriptors are reversed (rrev[W-1-xr] = R[xr]) so that the matches of
// consecutive disparities are consecutive in memory and the output is written contiguously along
// D. On this Zen/AVX2 class of CPUs, scalar POPCNT (several per cycle) beats a pshufb nibble-LUT
// kernel, whose 256-bit ops are split in two; the loop is simple enough to keep it scalar.
template <int kWords>
void HammingRow(const CensusDescriptors& left, const CensusDescriptors& right, int y,
                int min_disparity, int num_disparities, uint8_t worst, std::vector<uint64_t>* rrev,
                CostVolume* cost) {
  const int width = left.width;
  rrev->resize(static_cast<size_t>(kWords) * width);
  for (int w = 0; w < kWords; ++w) {
    const uint64_t* src = right.row(w, y);
    uint64_t* dst = rrev->data() + static_cast<size_t>(w) * width;
    for (int j = 0; j < width; ++j) dst[j] = src[width - 1 - j];
  }
  const uint64_t* l0 = left.row(0, y);
  const uint64_t* l1 = left.row(kWords - 1, y);
  for (int x = 0; x < width; ++x) {
    uint8_t* out = cost->pixel<uint8_t>(y, x);
    int kb, ke;
    ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
    FillOutside(out, kb, ke, num_disparities, worst);
    const uint64_t* r0 = rrev->data() + (width - 1 - x + min_disparity);
    const uint64_t a = l0[x];
    if (kWords == 1) {
      for (int k = kb; k < ke; ++k) out[k] = Popcount(a ^ r0[k]);
    } else {
      const uint64_t* r1 = r0 + width;
      const uint64_t b = l1[x];
      for (int k = kb; k < ke; ++k) {
        out[k] = static_cast<uint8_t>(Popcount(a ^ r0[k]) + Popcount(b ^ r1[k]));
      }
    }
  }
}

}  // namespace

void HammingCostVolume(const Context& context, const CensusDescriptors& left,
                       const CensusDescriptors& right, int min_disparity, int num_disparities,
                       CostVolume* cost) {
  if (left.width != right.width || left.height != right.height || left.num_bits != right.num_bits ||
      left.num_words != right.num_words || left.num_words < 1 || left.num_words > 2 ||
      left.bits.size() != static_cast<size_t>(left.num_words) * left.width * left.height ||
      right.bits.size() != left.bits.size()) {
    throw InvalidArgument("Hamming cost: left descriptors " + std::to_string(left.width) + "x" +
                          std::to_string(left.height) + "x" + std::to_string(left.num_bits) +
                          " bits and right " + std::to_string(right.width) + "x" +
                          std::to_string(right.height) + "x" + std::to_string(right.num_bits) +
                          " bits; expected equal, non-empty, 1 or 2 words");
  }
  if (num_disparities <= 0) {
    throw InvalidArgument("Hamming cost: disparity range must hold at least one level, got " +
                          std::to_string(num_disparities));
  }
  PrepareVolume(context, left.width, left.height, min_disparity, num_disparities, CostType::kU8,
                "census", cost);
  const uint8_t worst = static_cast<uint8_t>(cost->WorstValue());
  ParallelFor(0, left.height, kRowGrain, [&](int y0, int y1) {
    std::vector<uint64_t> rrev;
    for (int y = y0; y < y1; ++y) {
      if (left.num_words == 1) {
        HammingRow<1>(left, right, y, min_disparity, num_disparities, worst, &rrev, cost);
      } else {
        HammingRow<2>(left, right, y, min_disparity, num_disparities, worst, &rrev, cost);
      }
    }
  });
}

}  // namespace stereo::census
