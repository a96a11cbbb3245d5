// Private to the fused census > sgm > wta kernel: the two views' census descriptors transformed
// in blocks of rows by whichever sweep needs a block first, instead of a whole-image pass (and a
// parallel loop with its closing barrier) before the sweeps. The top-down sweep transforms the
// blocks it reaches first, the bottom-up one the others, so the work splits between the two
// however fast each runs; a sweep that needs a block the other is transforming sleeps on that
// block's mutex until it is done (only near where the sweeps meet; no spinning, which on a loaded
// machine would burn the time slice the other thread needs). Same descriptors as
// census::CensusTransform, bit for bit.
#pragma once

#include <algorithm>
#include <atomic>
#include <memory>
#include <mutex>

#include <opencv2/core.hpp>

#include "stereo/base/parallel.h"
#include "stereo/census/census_costs.h"

namespace stereo::aggregation::fused_internal {

class CensusBlocks {
 public:
  static constexpr int kRows = 16;  // rows per block (each block pads 2 * window_h / 2 rows more)

  // The gray images and the descriptors (shaped by census::ShapeCensusDescriptors) must outlive it.
  CensusBlocks(const cv::Mat* left_gray, const cv::Mat* right_gray, int window_w, int window_h,
               census::CensusDescriptors* left, census::CensusDescriptors* right)
      : left_gray_(left_gray), right_gray_(right_gray), window_w_(window_w), window_h_(window_h),
        left_(left), right_(right), height_(left_gray->rows), blocks_((height_ + kRows - 1) / kRows),
        done_(new std::atomic<bool>[blocks_]), locks_(new std::mutex[blocks_]) {
    for (int b = 0; b < blocks_; ++b) done_[b].store(false, std::memory_order_relaxed);
  }

  // Returns once both views' descriptors of row y are complete, transforming its block unless
  // another thread has (or is: then it waits for it). A failed transform's exception leaves the
  // block to the next caller.
  void Ensure(int y) {
    const int block = y / kRows;
    if (done_[block].load(std::memory_order_acquire)) return;
    std::lock_guard<std::mutex> lock(locks_[block]);
    if (done_[block].load(std::memory_order_relaxed)) return;
    Transform(block);
    done_[block].store(true, std::memory_order_release);
  }

  // Every block, in parallel (for kernels that read any row at any time: the bounded sweeps).
  void EnsureAll() {
    ParallelFor(0, blocks_, 1, [&](int b0, int b1) {
      for (int b = b0; b < b1; ++b) Ensure(b * kRows);
    });
  }

 private:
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
  std::unique_ptr<std::atomic<bool>[]> done_;
  std::unique_ptr<std::mutex[]> locks_;  // held while a block is transformed
};

}  // namespace stereo::aggregation::fused_internal
