// Left-right consistency check with outlier classification (Mei et al. 2011).
//
// Rule, for a left pixel (x, y) with disparity d (NaN = already invalid):
//   consistent  iff d is valid, xr = round(x - d) (half away from zero) lies in [0, W),
//               dR = right(y, xr) is valid and |d - dR| <= max_diff.
// Every other pixel becomes NaN and gets a class in `outliers`:
//   kMismatch   iff some integer candidate disparity c in [min_disparity, max_disparity) with
//               xr = x - c in [0, W) has a valid right disparity with |c - right(y, xr)| <= max_diff,
//               i.e. the epipolar line of (x, y) crosses the right disparity map, so a correct
//               match exists but was not found;
//   kOcclusion  otherwise (no right pixel maps back onto (x, y): it is hidden in the right view).
// Consistent pixels get kConsistent and keep their value unchanged. The stage also sets
// disparity.confidence to 0 at rejected pixels when a confidence map of the same size exists.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct LrCheckOptions {
  float max_diff = 1.0f;  // see Schema()
  static OptionsSchema<LrCheckOptions> Schema() {
    return OptionsSchema<LrCheckOptions>()
        .Float("max_diff", &LrCheckOptions::max_diff, "largest allowed |d - dR| in pixels").Min(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Applies the check in place to `disparity` (CV_32FC1) against `disparity_right` (same size) and
// writes `outliers` (CV_8UC1, same size). [min_disparity, max_disparity) is the search range used
// for the mismatch test (max exclusive). Throws InvalidArgument on bad sizes, types or range.
void LeftRightCheck(const LrCheckOptions& options, const cv::Mat& disparity_right,
                    int min_disparity, int max_disparity, cv::Mat* disparity, cv::Mat* outliers);

// LeftRightCheck in parts, for kernels that finish the two maps a row at a time: Begin validates
// (throwing as LeftRightCheck does) and shapes `outliers`; Row checks row y alone, once rows y of
// both maps are final (each row once, in any order, from any thread; `hit` is scratch of the
// calling thread). Begin and then Row on every row is LeftRightCheck.
void BeginLeftRightCheck(const LrCheckOptions& options, const cv::Mat& disparity_right, int min_disparity,
                         int max_disparity, const cv::Mat& disparity, cv::Mat* outliers);
void LeftRightCheckRow(const LrCheckOptions& options, const cv::Mat& disparity_right, int min_disparity,
                       int max_disparity, int y, cv::Mat* disparity, cv::Mat* outliers,
                       std::vector<unsigned char>* hit);

// Stage "lr_check": reads disparity and disparity_right, writes disparity and outliers.
class LrCheckStage : public RegisteredStage<LrCheckStage, LrCheckOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "lr_check", StageKind::kRefinement,
      "left-right consistency check; classifies rejects as occlusion/mismatch"};
  explicit LrCheckStage(const LrCheckOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity | kFieldDisparityRight; }
  FieldSet outputs() const override { return kFieldDisparity | kFieldOutliers; }
  void Run(const Context& context, StereoFrame* frame) const override;
  const LrCheckOptions& options() const { return options_; }

  // Run in parts, for a fused kernel that finishes the maps row by row (stereo/aggregation/fused.h):
  // Begin once both maps are shaped (throws as Run does), Row for every row as above, End after
  // the last (the confidence rule). Begin, every Row, End leave the frame exactly as Run does.
  void Begin(StereoFrame* frame) const;
  void Row(StereoFrame* frame, int y, std::vector<unsigned char>* hit) const;
  void End(StereoFrame* frame) const;

 private:
  LrCheckOptions options_;
};

}  // namespace stereo::refine
