// Private to the fused census > sgm > wta kernel: the two views' census descriptors transformed
// in blocks of rows by whichever sweep needs a block first, instead of a whole-image pass (and a
// parallel loop with its closing barrier) before the sweeps. The top-down sweep transforms the
// blocks it reaches first, the bottom-up one the others, so the work splits between the two
// however fast each runs; a sweep that needs a block the other is transforming sleeps on that
// block's mutex until it is done (only near where the sweeps meet; no spinning, which on a loaded
// machine would burn the time slice the other thread needs). The gray images are converted the
// same way, by blocks of rows as the census blocks need them (a whole-image conversion of both
// views on the calling thread was ~0.3 ms before the sweeps could start, ~1.5 % of the KITTI
// frame with 2 threads). Same gray values (cv::cvtColor converts row by row) and descriptors as
// Image::Gray + census::CensusTransform, bit for bit.
#pragma once

#include <algorithm>
#include <atomic>
#include <memory>
#include <mutex>

#include <opencv2/core.hpp>

#include "stereo/base/parallel.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/image.h"

namespace stereo::aggregation::fused_internal {

class CensusBlocks {
 public:
  static constexpr int kRows = 16;  // rows per block (each block pads 2 * window_h / 2 rows more)

  // left / right: the views' pixels (Image::pixels: CV_32FC1 is used as is, CV_32FC3 converted
  // by Image::ColourToGray, as Image::Gray does, into *left_gray / *right_gray, which it shapes).
  // The descriptors must be shaped (census::ShapeCensusDescriptors, on Gray-shaped images). All
  // must outlive it.
  CensusBlocks(const cv::Mat& left, const cv::Mat& right, cv::Mat* left_gray, cv::Mat* right_gray, int window_w,
               int window_h, census::CensusDescriptors* left_out, census::CensusDescriptors* right_out)
      : left_(left), right_(right), window_w_(window_w), window_h_(window_h), left_out_(left_out),
        right_out_(right_out), height_(left.rows), blocks_((height_ + kRows - 1) / kRows),
        done_(new std::atomic<bool>[blocks_]), locks_(new std::mutex[blocks_]),
        gray_done_(new std::atomic<bool>[blocks_]), gray_locks_(new std::mutex[blocks_]) {
    left_gray_ = ShapeGray(left, left_gray);
    right_gray_ = ShapeGray(right, right_gray);
    for (int b = 0; b < blocks_; ++b) {
      done_[b].store(false, std::memory_order_relaxed);
      gray_done_[b].store(left.channels() == 1, std::memory_order_relaxed);  // nothing to convert
    }
  }

  // The views' gray images (CV_32FC1, as Image::Gray returns them), whose rows hold their values
  // only once a block needing them ran: their shapes are for ShapeCensusDescriptors.
  const cv::Mat& left_gray() const { return left_gray_; }
  const cv::Mat& right_gray() const { return right_gray_; }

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
  static cv::Mat ShapeGray(const cv::Mat& pixels, cv::Mat* gray) {
    if (pixels.channels() == 1) return pixels;
    gray->create(pixels.rows, pixels.cols, CV_32FC1);  // kept between frames: no new pages
    return *gray;
  }

  void Transform(int block) {
    const int y0 = block * kRows, y1 = std::min(height_, y0 + kRows);
    // The gray rows the windows read (window_h / 2 < kRows: at most the neighbouring blocks).
    const int g0 = std::max(0, y0 - window_h_ / 2), g1 = std::min(height_, y1 + window_h_ / 2);
    for (int b = g0 / kRows; b <= (g1 - 1) / kRows; ++b) EnsureGray(b);
    census::CensusTransformRows(left_gray_, window_w_, window_h_, y0, y1, left_out_);
    census::CensusTransformRows(right_gray_, window_w_, window_h_, y0, y1, right_out_);
  }

  // Gray rows of block b of both views (held only while converting: a thread never holds two).
  void EnsureGray(int block) {
    if (gray_done_[block].load(std::memory_order_acquire)) return;
    std::lock_guard<std::mutex> lock(gray_locks_[block]);
    if (gray_done_[block].load(std::memory_order_relaxed)) return;
    const int y0 = block * kRows, y1 = std::min(height_, y0 + kRows);
    Image::ColourToGray(left_.rowRange(y0, y1), left_gray_.rowRange(y0, y1));
    Image::ColourToGray(right_.rowRange(y0, y1), right_gray_.rowRange(y0, y1));
    gray_done_[block].store(true, std::memory_order_release);
  }

  cv::Mat left_, right_;            // the views' pixels
  cv::Mat left_gray_, right_gray_;  // the pixels themselves when gray, else the converted rows
  int window_w_, window_h_;
  census::CensusDescriptors* left_out_;
  census::CensusDescriptors* right_out_;
  int height_, blocks_;
  std::unique_ptr<std::atomic<bool>[]> done_;
  std::unique_ptr<std::mutex[]> locks_;  // held while a block is transformed
  std::unique_ptr<std::atomic<bool>[]> gray_done_;
  std::unique_ptr<std::mutex[]> gray_locks_;  // held while a block's gray rows are converted
};

}  // namespace stereo::aggregation::fused_internal
