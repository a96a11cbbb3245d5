#include "stereo/refine/region_voting.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "refine_util.h"
#include "region_voting_rows.h"
#include "region_voting_winner.h"
#include "stereo/core/simd.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

namespace {
constexpr int kColumnGrain = RegionVotingBuffers::kColumnGrain;
constexpr int kBandRows = RegionVotingBuffers::kBandRows;
static_assert(kBandRows <= 64, "a band's filled rows are the bits of one uint64_t");

// Moves a window of rows [*w0, *w1] onto [y0, y1]: step(yy, 1) for each row that enters it,
// step(yy, -1) for each that leaves; a window disjoint from the new one starts again (reset(),
// then every row of the new one).
template <typename Reset, typename Step>
void SlideRows(int y0, int y1, int* w0, int* w1, Reset reset, Step step) {
  if (y0 > *w1 || y1 < *w0) {
    reset();
    for (int yy = y0; yy <= y1; ++yy) step(yy, 1);
  } else {
    for (int yy = *w0; yy < y0; ++yy) step(yy, -1);
    for (int yy = y0; yy < *w0; ++yy) step(yy, 1);
    for (int yy = y1 + 1; yy <= *w1; ++yy) step(yy, -1);
    for (int yy = *w1 + 1; yy <= y1; ++yy) step(yy, 1);
  }
  *w0 = y0;
  *w1 = y1;
}
}  // namespace

bool RegionVotingOptions::IsValid(std::string* error) const {
  return Schema().Check(*this, error) && ArmOptions().IsValid(error);
}

int RegionVoting(const RegionVotingOptions& options, const support::CrossArms& arms,
                 int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers) {
  RegionVotingBuffers buffers;
  return RegionVoting(options, arms, min_disparity, max_disparity, disparity, outliers, &buffers);
}

int RegionVoting(const RegionVotingOptions& options, const support::CrossArms& arms,
                 int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers,
                 RegionVotingBuffers* buffers) {
  const std::string stage = "region_voting";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  const int width = disparity->cols, height = disparity->rows;
  for (const cv::Mat* arm : {&arms.left, &arms.right, &arms.up, &arms.down}) {
    if (arm->type() != CV_16SC1) throw InvalidArgument(stage + ": cross arms must be CV_16SC1");
    internal::CheckSize(*arm, width, height, stage, "cross arms");
  }
  const bool classify = outliers != nullptr && !outliers->empty();
  if (classify) internal::CheckOutliers(*outliers, width, height, stage);
  if (max_disparity <= min_disparity) {
    throw InvalidArgument(stage + ": empty disparity range [" + std::to_string(min_disparity) + ", " +
                          std::to_string(max_disparity) + ")");
  }
  const int num_bins = max_disparity - min_disparity;

  // Row prefix sums of `voters` (pixels with a bin) and `changed` (pixels filled by the previous
  // iteration) give a region's counts: the voters skip regions with too few votes before any
  // histogram is built, and a region without changes has the vote set it failed with last time.
  cv::Mat& changed = buffers->changed;
  cv::Mat& voters = buffers->voters;
  changed.create(height, width + 1, CV_32SC1);  // read from the second iteration on
  voters.create(height, width + 1, CV_32SC1);
  // Bin of each pixel of the previous map; num_bins (a dummy bin that never wins) = none, so the
  // vote loop needs no test.
  cv::Mat& bins = buffers->bins;
  bins.create(height, width, CV_32SC1);
  // Runs of equal bins along each row: a region row votes run by run (KITTI-like maps hold long
  // runs of one integer disparity), adding the overlap length at once. Per row, run r holds the
  // columns (run_last[r - 1], run_last[r]] (run_last[-1] = -1) of bin run_bin[r], and run_of[x]
  // is the run of column x: a segment's runs are then known without walking it, and their
  // lengths are independent loads (no chain through the run ends).
  cv::Mat& run_of = buffers->run_of;
  cv::Mat& run_last = buffers->run_last;
  cv::Mat& run_bin = buffers->run_bin;
  run_of.create(height, width, CV_32SC1);
  run_last.create(height, width, CV_32SC1);
  run_bin.create(height, width, CV_32SC1);
  cv::Mat& previous = buffers->previous;
  int filled = 0;
  // Per row: every voter's value is an integer (then it equals its bin's disparity).
  std::vector<char> integral_rows(height);
  // Rows whose values the last iteration changed (all before the first): only they need their
  // copy in `previous`, bins, voter sums, runs and change sums rebuilt; the other rows' are
  // still exact. changed_nonzero: rows whose change sums may not be all zero (any row before
  // the second iteration, whose sums are the first to be read).
  std::vector<char> row_changed(height, 1), changed_nonzero(height, 1);
#ifdef STEREO_SIMD_X86
  const bool avx512 = ActiveSimd() == SimdLevel::kAvx512;
#endif
  const bool vector_rows = ActiveSimd() == SimdLevel::kAvx512 && internal::VoteRowAvx512Fits(min_disparity, num_bins);
  // The vote's tasks: bands of kBandRows rows, each cut into chunks of kColumnGrain columns,
  // band-major. The row passes go in rows and ParallelFor gives the first part of a range to the
  // calling thread, the rest to the other, so a thread mostly votes in the rows whose tables it
  // built itself: on this kind of machine data one core wrote is read by the other at about
  // DRAM speed (tasks of whole columns split the image the other way and read every row).
  const int num_chunks = (width + kColumnGrain - 1) / kColumnGrain;
  const int num_bands = (height + kBandRows - 1) / kBandRows;
  const int num_tasks = num_bands * num_chunks;
  std::vector<std::vector<int>>& holes_per_task = buffers->holes_per_task;
  holes_per_task.resize(num_tasks);
  std::vector<uint64_t>& filled_rows = buffers->filled_rows;
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    if (iteration == 0) disparity->copyTo(previous);
    if (iteration > 0) {
      for (int band = 0; band < num_bands; ++band) {
        uint64_t rows = 0;
        for (int c = 0; c < num_chunks; ++c) rows |= filled_rows[static_cast<size_t>(band) * num_chunks + c];
        const int y_end = std::min(height, (band + 1) * kBandRows);
        for (int y = band * kBandRows; y < y_end; ++y) row_changed[y] = (rows >> (y - band * kBandRows)) & 1;
      }
    }
    // Rows are independent (row prefix sums): in parallel. A row the last vote filled gets its
    // change sums (pixels NaN in `previous`, valid now) before its copy is renewed; a row it
    // did not fill has none (zeroed if the iteration before had some).
    ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
      for (int y = y_begin; y < y_end; ++y) {
        if (iteration > 0) {
          int* changed_row = changed.ptr<int>(y);
          if (!row_changed[y]) {
            if (changed_nonzero[y]) std::fill(changed_row, changed_row + width + 1, 0);
            changed_nonzero[y] = 0;
            continue;
          }
          const float* before = previous.ptr<float>(y);
          const float* after = disparity->ptr<float>(y);
          changed_nonzero[y] = 1;
#ifdef STEREO_SIMD_X86
          if (avx512) {  // one vector pass (scalar: ~0.9 ms more CPU a KITTI frame)
            internal::ChangedRowAvx512(after, width, previous.ptr<float>(y), changed_row);
          } else
#endif
          {
            int so_far = 0;  // a local: see BuildVoteRowScalar
            changed_row[0] = 0;  // reused buffers hold an earlier frame's (or no) values here
            for (int x = 0; x < width; ++x) {
              so_far += static_cast<int>(!DisparityMap::IsValid(before[x]) & DisparityMap::IsValid(after[x]));
              changed_row[x + 1] = so_far;
            }
            std::copy(after, after + width, previous.ptr<float>(y));
          }
        }
        const float* row = previous.ptr<float>(y);
        internal::VoteRow tables;
        tables.bins = bins.ptr<int>(y);
        tables.voters = voters.ptr<int>(y);
        tables.run_of = run_of.ptr<int>(y);
        tables.run_last = run_last.ptr<int>(y);
        tables.run_bin = run_bin.ptr<int>(y);
        integral_rows[y] = vector_rows ? internal::BuildVoteRowAvx512(row, width, min_disparity, num_bins, tables)
                                       : internal::BuildVoteRowScalar(row, width, min_disparity, num_bins, tables);
      }
    });
    // An integer map (WTA without subpixel, after the LR check): the winner's voters all hold
    // the winner's disparity, so their mean is that integer exactly (the double sum of equal
    // integers is exact) and the region need not be walked again.
    const bool integral_map =
        std::all_of(integral_rows.begin(), integral_rows.end(), [](char c) { return c != 0; });
    // The row segments of a region depend only on the row and the column (each row's own
    // horizontal arms at column x), so the pixels of one column share them: walking a column,
    // its histogram keeps the rows of the last region and only adds and removes the rows by
    // which the next region differs. Every region reads the previous map, so the tasks are
    // independent. A task visits its holes row by row, each column with its own histogram, so
    // that its columns' regions read the same rows while they are in L1 (column by column, each
    // walk fetched every row's lines of the arms and tables again).
    filled_rows.assign(num_tasks, 0);
    std::vector<int> filled_per_task(num_tasks, 0);
    ParallelFor(0, num_tasks, 1, [&](int task, int) {
      const int band = task / num_chunks, chunk = task % num_chunks;
      const int x_begin = chunk * kColumnGrain, columns = std::min(kColumnGrain, width - x_begin);
      const int y_first = band * kBandRows, y_stop = std::min(height, y_first + kBandRows);
      // The task's holes in raster order; after the first iteration only those still open.
      std::vector<int>& holes = holes_per_task[task];
      if (iteration == 0) {
        holes.clear();
        for (int y = y_first; y < y_stop; ++y) {
          const float* row = previous.ptr<float>(y) + x_begin;
          for (int i = 0; i < columns; ++i) {
            if (!DisparityMap::IsValid(row[i])) holes.push_back((y - y_first) * kColumnGrain + i);
          }
        }
      } else {
        size_t kept = 0;
        for (const int hole : holes) {
          const int y = y_first + hole / kColumnGrain, i = hole % kColumnGrain;
          if (!DisparityMap::IsValid(previous.ptr<float>(y)[x_begin + i])) holes[kept++] = hole;
        }
        holes.resize(kept);
      }
      if (holes.empty()) return;
      const bool need_changed = iteration > 0;
      // Per column: its histogram (votes[num_bins] is the dummy bin of non-voters, never
      // scanned for the winner) and the rows whose votes it holds.
      const int stride = num_bins + 1;
      std::vector<int> all_votes(static_cast<size_t>(columns) * stride, 0);
      int have0[kColumnGrain], have1[kColumnGrain];
      std::fill(have0, have0 + kColumnGrain, 0);
      std::fill(have1, have1 + kColumnGrain, -1);
      // Per column the same sliding window for the region's counts of voters and changes
      // (rows [count0, count1]): one step to the next hole adds and removes the few rows by
      // which the regions differ, where a count from scratch walked every row of the region.
      int count0[kColumnGrain], count1[kColumnGrain], voters_in[kColumnGrain], changed_in[kColumnGrain];
      std::fill(count0, count0 + kColumnGrain, 0);
      std::fill(count1, count1 + kColumnGrain, -1);
      std::fill(voters_in, voters_in + kColumnGrain, 0);
      std::fill(changed_in, changed_in + kColumnGrain, 0);
      int count = 0;
      uint64_t rows_filled = 0;
      for (const int hole : holes) {
        const int y = y_first + hole / kColumnGrain, i = hole % kColumnGrain, x = x_begin + i;
        int* votes = &all_votes[static_cast<size_t>(i) * stride];
        auto segment = [&](int yy, int* x0, int* x1) {
          *x0 = std::max(0, x - arms.left.ptr<short>(yy)[x]);
          *x1 = std::min(width - 1, x + arms.right.ptr<short>(yy)[x]);
        };
        // Adds (sign 1) or removes (-1) the votes of row yy's segment, run by run: the first
        // and the last run clipped to the segment, the ones between whole. It and count_row are
        // inlined into SlideRows: as calls (GCC's choice) each row paid the call and rebuilt the
        // row pointers (KITTI, one thread: region_voting ~19.6 -> ~17.5 ms).
        auto vote_row = [&](int yy, int sign) __attribute__((always_inline)) {
          const int* of_row = run_of.ptr<int>(yy);
          const int* last_row = run_last.ptr<int>(yy);
          const int* run_bin_row = run_bin.ptr<int>(yy);
          int x0, x1;
          segment(yy, &x0, &x1);
          const int r0 = of_row[x0], r1 = of_row[x1];
          if (r0 == r1) {
            votes[run_bin_row[r0]] += sign * (x1 - x0 + 1);
            return;
          }
          votes[run_bin_row[r0]] += sign * (last_row[r0] - x0 + 1);
          for (int r = r0 + 1; r < r1; ++r) votes[run_bin_row[r]] += sign * (last_row[r] - last_row[r - 1]);
          votes[run_bin_row[r1]] += sign * (x1 - last_row[r1 - 1]);
        };
        const int y0 = std::max(0, y - arms.up.ptr<short>(y)[x]);
        const int y1 = std::min(height - 1, y + arms.down.ptr<short>(y)[x]);
        // Adds (sign 1) or removes (-1) row yy's segment to the counts.
        auto count_row = [&](int yy, int sign) __attribute__((always_inline)) {
          int x0, x1;
          segment(yy, &x0, &x1);
          const int* v = voters.ptr<int>(yy);
          voters_in[i] += sign * (v[x1 + 1] - v[x0]);
          if (need_changed) {
            const int* c = changed.ptr<int>(yy);
            changed_in[i] += sign * (c[x1 + 1] - c[x0]);
          }
        };
        SlideRows(y0, y1, &count0[i], &count1[i], [&]() { voters_in[i] = changed_in[i] = 0; }, count_row);
        // After the first iteration most regions saw no change: that test first.
        if (need_changed && changed_in[i] == 0) continue;
        // Voters in the region: the vote total S.
        const int total = voters_in[i];
        if (total <= options.tau_s) continue;
        SlideRows(y0, y1, &have0[i], &have1[i], [&]() { std::fill(votes, votes + stride, 0); }, vote_row);
        // Most votes, ties: the lower bin. total > tau_s >= 0, so some real bin has votes.
#ifdef STEREO_SIMD_X86
        const int winner = avx512 ? internal::FirstMaxBinAvx512(votes, num_bins)
                                  : internal::FirstMaxBinScalar(votes, num_bins);
#else
        const int winner = internal::FirstMaxBinScalar(votes, num_bins);
#endif
        if (static_cast<double>(votes[winner]) > options.tau_h * static_cast<double>(total)) {
          double mean = winner + min_disparity;
          if (!integral_map) {
            // The winner's values summed in region order, as a per-bin running sum would.
            double sum = 0.0;
            for (int yy = y0; yy <= y1; ++yy) {
              const float* row = previous.ptr<float>(yy);
              const int* bin_row = bins.ptr<int>(yy);
              int x0, x1;
              segment(yy, &x0, &x1);
              for (int xx = x0; xx <= x1; ++xx) {
                if (bin_row[xx] == winner) sum += row[xx];
              }
            }
            mean = sum / votes[winner];
          }
          disparity->ptr<float>(y)[x] = static_cast<float>(mean);
          if (classify) outliers->ptr<unsigned char>(y)[x] = kConsistent;
          rows_filled |= uint64_t{1} << (y - y_first);
          ++count;
        }
      }
      filled_per_task[task] = count;
      filled_rows[task] = rows_filled;
    });
    int changed_pixels = 0;
    for (int c : filled_per_task) changed_pixels += c;
    filled += changed_pixels;
    if (changed_pixels == 0) break;
  }
  return filled;
}

void RegionVotingStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "region_voting", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(),
                      "region_voting", "disparity");
  std::lock_guard<std::mutex> lock(mutex_);
  support::ComputeCrossArms(frame->left, options_.ArmOptions(), &buffers_.arms);
  RegionVoting(options_, buffers_.arms, frame->min_disparity, frame->max_disparity,
               &frame->disparity.values, &frame->outliers, &buffers_);
}

}  // namespace stereo::refine
