// Private to the fused census > sgm > wta kernel: the two views' census descriptors transformed
// in blocks of rows by whichever sweep needs a block first, instead of a whole-image pass (and a
// parallel loop with its closing barrier) before the sweeps. The top-down sweep transforms the
// blocks it reaches first, the bottom-up one the others, so the work splits between the two
// however fast each runs; a sweep that needs a block the other is transforming waits for it
// (only near where the sweeps meet). Same descriptors as census::CensusTransform, bit for bit.
#pragma once

#include <algorithm>
#include <atomic>
#include <memory>
#include <thread>

#include <opencv2/core.hpp>

#include "stereo/base/parallel.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

namespace stereo::aggregation::fused_internal {

class CensusBlocks {
 public:
  static constexpr int kRows = 16;  // rows per block (each block pads 2 * window_h / 2 rows more)

  // The gray images and the descriptors (shaped by census::ShapeCensusDescriptors) must outlive it.
  CensusBlocks(const cv::Mat* left_gray, const cv::Mat* right_gray, int window_w, int window_h,
               census::CensusDescriptors* left, census::CensusDescriptors* right)
      : left_gray_(left_gray), right_gray_(right_gray), window_w_(window_w), window_h_(window_h),
        left_(left), right_(right), height_(left_gray->rows), blocks_((height_ + kRows - 1) / kRows),
        state_(new std::atomic<int>[blocks_]) {
    for (int b = 0; b < blocks_; ++b) state_[b].store(kFree, std::memory_order_relaxed);
  }

  // Returns once both views' descriptors of row y are complete (transforming its block if no
  // other thread is). Rethrows a failed transform's exception, leaving the block to the next caller.
  void Ensure(int y) {
    std::atomic<int>& state = state_[y / kRows];
    if (state.load(std::memory_order_acquire) == kDone) return;
    for (int spins = 0;; ++spins) {
      int expected = kFree;
      if (state.compare_exchange_strong(expected, kBusy, std::memory_order_acq_rel)) {
        try {
          Transform(y / kRows);
        } catch (...) {
          state.store(kFree, std::memory_order_release);
          throw;
        }
        state.store(kDone, std::memory_order_release);
        return;
      }
      if (expected == kDone) return;
      // Another thread transforms it (~0.1 ms): pause, and give the core away on a loaded machine.
#ifdef STEREO_SIMD_X86
      _mm_pause();
#endif
      if (spins > 256) std::this_thread::yield();
    }
  }

  // Every block, in parallel (for kernels that read any row at any time: the bounded sweeps).
  void EnsureAll() {
    ParallelFor(0, blocks_, 1, [&](int b0, int b1) {
      for (int b = b0; b < b1; ++b) Ensure(b * kRows);
    });
  }

 private:
  static constexpr int kFree = 0, kBusy = 1, kDone = 2;

  void Transform(int block) {
    const int y0 = block * kRows, y1 = std::min(height_, y0 + kRows);
    census::CensusTransformRows(*left_gray_, window_w_, window_h_, y0, y1, left_);
    census::CensusTransformRows(*right_gray_, window_w_, window_h_, y0, y1, right_);
  }

  const cv::Mat* left_gray_;
  const cv::Mat* right_gray_;
  int window_w_, window_h_;
  census::CensusDescriptors* left_;
  census::CensusDescriptors* right_;
  int height_, blocks_;
  std::unique_ptr<std::atomic<int>[]> state_;
};

}  // namespace stereo::aggregation::fused_internal
