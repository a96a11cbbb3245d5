#include "stereo/refine/region_voting.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/error.h"
#include "stereo/core/frame.h"
#include "stereo/core/parallel.h"

namespace stereo::refine {

bool RegionVotingOptions::IsValid(std::string* error) const {
  if (tau_s < 0) {
    *error = "tau_s must be >= 0 votes, got " + std::to_string(tau_s);
    return false;
  }
  if (!(tau_h >= 0.0f && tau_h < 1.0f)) {
    *error = "tau_h must be in [0, 1), got " + FormatFloatOption(tau_h);
    return false;
  }
  if (iterations < 1 || iterations > 100) {
    *error = "iterations must be in 1..100, got " + std::to_string(iterations);
    return false;
  }
  return ArmOptions().IsValid(error);
}

int RegionVoting(const RegionVotingOptions& options, const aggregation::CrossArms& arms,
                 int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers) {
  const std::string stage = "region_voting";
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(stage + ": " + error);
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

  int filled = 0;
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    const cv::Mat previous = disparity->clone();
    std::vector<int> filled_per_chunk((height + internal::kRowGrain - 1) / internal::kRowGrain, 0);
    ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
      std::vector<int> votes(num_bins, 0);
      std::vector<double> sums(num_bins, 0.0);
      std::vector<int> touched;
      int count = 0;
      for (int y = y_begin; y < y_end; ++y) {
        for (int x = 0; x < width; ++x) {
          if (DisparityMap::IsValid(previous.ptr<float>(y)[x])) continue;
          int total = 0;
          touched.clear();
          // Clamped so that hand-made arms cannot leave the image.
          const int y0 = std::max(0, y - arms.up.ptr<short>(y)[x]);
          const int y1 = std::min(height - 1, y + arms.down.ptr<short>(y)[x]);
          for (int yy = y0; yy <= y1; ++yy) {
            const float* row = previous.ptr<float>(yy);
            const int x0 = std::max(0, x - arms.left.ptr<short>(yy)[x]);
            const int x1 = std::min(width - 1, x + arms.right.ptr<short>(yy)[x]);
            for (int xx = x0; xx <= x1; ++xx) {
              const float d = row[xx];
              if (!DisparityMap::IsValid(d)) continue;
              const double bin = std::round(static_cast<double>(d)) - min_disparity;
              if (!(bin >= 0.0 && bin < num_bins)) continue;
              const int b = static_cast<int>(bin);
              if (votes[b] == 0) touched.push_back(b);
              ++votes[b];
              sums[b] += d;
              ++total;
            }
          }
          int winner = -1;
          for (int b : touched) {
            if (winner < 0 || votes[b] > votes[winner] || (votes[b] == votes[winner] && b < winner)) {
              winner = b;
            }
          }
          if (total > options.tau_s &&
              static_cast<double>(votes[winner]) > options.tau_h * static_cast<double>(total)) {
            disparity->ptr<float>(y)[x] = static_cast<float>(sums[winner] / votes[winner]);
            if (classify) outliers->ptr<unsigned char>(y)[x] = kConsistent;
            ++count;
          }
          for (int b : touched) {
            votes[b] = 0;
            sums[b] = 0.0;
          }
        }
      }
      filled_per_chunk[y_begin / internal::kRowGrain] = count;
    });
    int changed = 0;
    for (int c : filled_per_chunk) changed += c;
    filled += changed;
    if (changed == 0) break;
  }
  return filled;
}

void RegionVotingStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "region_voting", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(),
                      "region_voting", "disparity");
  const aggregation::CrossArms arms = aggregation::ComputeCrossArms(frame->left, options_.ArmOptions());
  RegionVoting(options_, arms, frame->min_disparity, frame->max_disparity, &frame->disparity.values,
               &frame->outliers);
}

}  // namespace stereo::refine
