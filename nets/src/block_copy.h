// Copies of many byte ranges (concatenation, strided narrowing), split into fixed pieces that run
// in parallel; large destinations are written with streaming stores (see streaming_store.h).
#pragma once

#include <cstddef>
#include <vector>

namespace stereo::nn::detail {

struct CopyRange {
  char* dst;
  const char* src;
  size_t bytes;
};

// Performs every copy (ranges must not overlap each other's destinations). The split into
// pieces depends only on the ranges, and a copy has no arithmetic, so the result is the same for
// any thread count.
void CopyRanges(const std::vector<CopyRange>& ranges);

}  // namespace stereo::nn::detail
