// Depth-discontinuity adjustment (Mei et al. 2011, section 2.4): moves disparity edges onto the
// edge whose matching cost says so.
//
// Two passes, horizontal then vertical; each reads the map left by the previous pass. In the
// horizontal pass a valid pixel p = (x, y) lies on an edge iff a valid neighbour n in {(x-1, y),
// (x+1, y)} has |d(n) - d(p)| > edge_threshold. Its candidates are those edge neighbours. Every
// candidate's disparity is looked up in p's cost curve at k = round(d) - min_disparity; a
// candidate outside the volume's range is skipped, and p's own cost is the worst value when its
// disparity is outside the range. p takes the candidate disparity (unrounded) with the best cost
// if that is strictly better than p's own; ties between candidates go to the first (left, then
// right). The vertical pass does the same with (x, y-1), (x, y+1).
// Cost polarity: for Polarity::kCost lower is better, for Polarity::kSimilarity higher is better.
// NaN pixels are neither changed nor used.
#pragma once

#include <mutex>
#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/cost_volume.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct DiscontinuityOptions {
  float edge_threshold = 1.0f;  // see Schema()
  static OptionsSchema<DiscontinuityOptions> Schema() {
    return OptionsSchema<DiscontinuityOptions>()
        .Float("edge_threshold", &DiscontinuityOptions::edge_threshold,
               "|disparity jump| in pixels above which neighbours form an edge")
        .Min(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Adjusts `disparity` in place using `cost` (same width and height).
void AdjustDiscontinuities(const DiscontinuityOptions& options, const CostVolume& cost,
                           cv::Mat* disparity);

// The two intermediate maps of AdjustDiscontinuities, kept by a stage so that consecutive frames
// reuse their pages (a fresh page costs a zeroing fault on first touch).
struct DiscontinuityBuffers {
  cv::Mat vertical;  // the result, before it is copied into the caller's map
};

// The same, with its maps in *buffers (reused when the sizes match); the result is copied into
// *disparity, which keeps its own buffer. Identical results.
void AdjustDiscontinuities(const DiscontinuityOptions& options, const CostVolume& cost,
                           cv::Mat* disparity, DiscontinuityBuffers* buffers);

// Stage "discontinuity": reads disparity and cost, writes disparity.
class DiscontinuityStage : public RegisteredStage<DiscontinuityStage, DiscontinuityOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "discontinuity", StageKind::kRefinement,
      "moves disparity edges to the neighbour with the better matching cost"};
  explicit DiscontinuityStage(const DiscontinuityOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity | kFieldCost; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  DiscontinuityOptions options_;
  // Guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable DiscontinuityBuffers buffers_;
};

}  // namespace stereo::refine
