#include "stereo/refine/region_voting.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

namespace {
constexpr int kColumnGrain = 16;  // columns per ParallelFor chunk of the vote

// std::round(v) for a float v (half away from zero), inline: the difference to the truncated
// value is exact (|v - trunc(v)| < 1, same sign), so the result is std::round's bit for bit,
// NaN and infinities included (a library call per pixel before).
inline float RoundHalfAway(float v) {
  const float t = std::trunc(v);
  return std::fabs(v - t) >= 0.5f ? t + std::copysign(1.0f, v) : t;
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

  // Row prefix sums count pixels in a region in O(vertical arm length): `voters` (pixels with a
  // bin) skips regions with too few votes before any histogram is built, and `changed` (pixels
  // filled by the previous iteration) skips pixels whose vote set is the same as last time (they
  // failed then, so they would fail again).
  auto region_count = [&](const cv::Mat& prefix, int y, int x) {
    const int y0 = std::max(0, y - arms.up.ptr<short>(y)[x]);
    const int y1 = std::min(height - 1, y + arms.down.ptr<short>(y)[x]);
    int count = 0;
    for (int yy = y0; yy <= y1; ++yy) {
      const int x0 = std::max(0, x - arms.left.ptr<short>(yy)[x]);
      const int x1 = std::min(width - 1, x + arms.right.ptr<short>(yy)[x]);
      count += prefix.ptr<int>(yy)[x1 + 1] - prefix.ptr<int>(yy)[x0];
    }
    return count;
  };
  cv::Mat& changed = buffers->changed;
  cv::Mat& voters = buffers->voters;
  changed.create(height, width + 1, CV_32SC1);
  changed.setTo(cv::Scalar(0));
  voters.create(height, width + 1, CV_32SC1);
  // Bin of each pixel of the previous map; num_bins (a dummy bin that never wins) = none, so the
  // vote loop needs no test.
  cv::Mat& bins = buffers->bins;
  bins.create(height, width, CV_32SC1);
  // Runs of equal bins along each row: a region row votes run by run (KITTI-like maps hold long
  // runs of one integer disparity), adding the overlap length at once.
  cv::Mat& run_ends = buffers->run_ends;
  run_ends.create(height, width, CV_32SC1);
  cv::Mat& previous = buffers->previous;
  int filled = 0;
  // Per row: every voter's value is an integer (then it equals its bin's disparity).
  std::vector<char> integral_rows(height);
  // Rows whose values the last iteration changed (all before the first): only they need their
  // copy in `previous`, bins, voter sums and runs rebuilt; the other rows' are still exact.
  std::vector<char> row_changed(height, 1);
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    if (iteration == 0) disparity->copyTo(previous);
    // Rows are independent (row prefix sums): in parallel.
    ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
      for (int y = y_begin; y < y_end; ++y) {
        if (!row_changed[y]) continue;
        if (iteration > 0) {
          const float* src = disparity->ptr<float>(y);
          std::copy(src, src + width, previous.ptr<float>(y));
        }
        const float* row = previous.ptr<float>(y);
        int* bin_row = bins.ptr<int>(y);
        int* voters_row = voters.ptr<int>(y);
        voters_row[0] = 0;
        // Branch-free (whether a pixel votes, and where runs end, follow the data): bitwise
        // operators on the tests and selects instead of jumps.
        bool integral = true;
        for (int x = 0; x < width; ++x) {
          const float rounded = RoundHalfAway(row[x]);
          const double bin = static_cast<double>(rounded) - min_disparity;
          // NaN and infinities fail one of the two (DisparityMap::IsValid is isfinite).
          const bool valid = (bin >= 0.0) & (bin < num_bins);
          bin_row[x] = valid ? static_cast<int>(bin) : num_bins;
          voters_row[x + 1] = voters_row[x] + static_cast<int>(valid);
          integral &= !valid | (row[x] == rounded);
        }
        integral_rows[y] = integral;
        // run_row[x]: x where the bin changes after x (or x is the last column), else
        // run_row[x + 1].
        int* run_row = run_ends.ptr<int>(y);
        int end = width - 1;
        run_row[width - 1] = end;
        for (int x = width - 2; x >= 0; --x) {
          end = bin_row[x + 1] != bin_row[x] ? x : end;
          run_row[x] = end;
        }
      }
    });
    // An integer map (WTA without subpixel, after the LR check): the winner's voters all hold
    // the winner's disparity, so their mean is that integer exactly (the double sum of equal
    // integers is exact) and the region need not be walked again.
    const bool integral_map =
        std::all_of(integral_rows.begin(), integral_rows.end(), [](char c) { return c != 0; });
    // The row segments of a region depend only on the row and the column (each row's own
    // horizontal arms at column x), so the pixels of one column share them: walking a column,
    // the histogram keeps the rows of the last region and only adds and removes the rows by
    // which the next region differs. Columns are independent (every region reads the previous
    // map): in parallel.
    std::vector<int> filled_per_chunk((width + kColumnGrain - 1) / kColumnGrain, 0);
    ParallelFor(0, width, kColumnGrain, [&](int x_begin, int x_end) {
      std::vector<int> votes(num_bins + 1, 0);
      // Bins that had votes since the last reset (listed once each, in first-vote order): the
      // winner search and the reset visit only them (a region holds a few distinct disparities,
      // the range up to 256).
      std::vector<int> touched;
      std::vector<char> listed(num_bins + 1, 0);
      touched.reserve(num_bins + 1);
      int count = 0;
      for (int x = x_begin; x < x_end; ++x) {
        auto segment = [&](int yy, int* x0, int* x1) {
          *x0 = std::max(0, x - arms.left.ptr<short>(yy)[x]);
          *x1 = std::min(width - 1, x + arms.right.ptr<short>(yy)[x]);
        };
        // Adds (sign 1) or removes (-1) the votes of row yy's segment, run by run.
        auto vote_row = [&](int yy, int sign) {
          const int* bin_row = bins.ptr<int>(yy);
          const int* run_row = run_ends.ptr<int>(yy);
          int x0, x1;
          segment(yy, &x0, &x1);
          for (int xx = x0; xx <= x1;) {
            const int b = bin_row[xx], last = std::min(run_row[xx], x1);
            if (!listed[b]) {
              listed[b] = 1;
              touched.push_back(b);
            }
            votes[b] += sign * (last - xx + 1);
            xx = last + 1;
          }
        };
        auto reset = [&]() {
          for (int b : touched) votes[b] = listed[b] = 0;
          touched.clear();
        };
        int have0 = 0, have1 = -1;  // rows whose votes the histogram holds
        reset();
        for (int y = 0; y < height; ++y) {
          if (DisparityMap::IsValid(previous.ptr<float>(y)[x])) continue;
          // After the first iteration most regions saw no change: that test first.
          if (iteration > 0 && region_count(changed, y, x) == 0) continue;
          // Voters in the region: the vote total S.
          const int total = region_count(voters, y, x);
          if (total <= options.tau_s) continue;
          const int y0 = std::max(0, y - arms.up.ptr<short>(y)[x]);
          const int y1 = std::min(height - 1, y + arms.down.ptr<short>(y)[x]);
          if (y0 > have1 || y1 < have0) {  // disjoint: start again
            reset();
            for (int yy = y0; yy <= y1; ++yy) vote_row(yy, 1);
          } else {
            for (int yy = have0; yy < y0; ++yy) vote_row(yy, -1);
            for (int yy = y0; yy < have0; ++yy) vote_row(yy, 1);
            for (int yy = y1 + 1; yy <= have1; ++yy) vote_row(yy, -1);
            for (int yy = have1 + 1; yy <= y1; ++yy) vote_row(yy, 1);
          }
          have0 = y0;
          have1 = y1;
          // Most votes, ties: the lower bin (the dummy bin never wins). total > tau_s >= 0, so
          // some real bin has votes and the winner is the one a scan of every bin would pick.
          int winner = num_bins;
          for (int b : touched) {
            if (b == num_bins || votes[b] == 0) continue;
            if (winner == num_bins || votes[b] > votes[winner] || (votes[b] == votes[winner] && b < winner)) {
              winner = b;
            }
          }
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
            ++count;
          }
        }
      }
      filled_per_chunk[x_begin / kColumnGrain] = count;
    });
    int changed_pixels = 0;
    for (int c : filled_per_chunk) changed_pixels += c;
    filled += changed_pixels;
    if (changed_pixels == 0) break;
    ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
      for (int y = y_begin; y < y_end; ++y) {
        const float* before = previous.ptr<float>(y);
        const float* after = disparity->ptr<float>(y);
        int* changed_row = changed.ptr<int>(y);
        for (int x = 0; x < width; ++x) {
          const bool now_filled = !DisparityMap::IsValid(before[x]) && DisparityMap::IsValid(after[x]);
          changed_row[x + 1] = changed_row[x] + (now_filled ? 1 : 0);
        }
        row_changed[y] = changed_row[width] > 0;
      }
    });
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
