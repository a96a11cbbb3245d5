// NaN-aware median filter on disparity maps (exact: the result is one input value or the mean of
// two).
//
// Output(x, y) = median of the valid values in the k x k window centred on (x, y), the window
// clipped to the image (no padding, so borders use fewer values). For an even number n of valid
// values the median is (v[n/2 - 1] + v[n/2]) / 2 of the sorted values. A window without valid
// values gives NaN. A NaN centre stays NaN unless fill_holes = true (then it gets the median of
// its valid neighbours).
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct MedianOptions {
  int kernel = 3;  // see Schema()
  bool fill_holes = false;
  static OptionsSchema<MedianOptions> Schema() {
    return OptionsSchema<MedianOptions>()
        .Int("k", &MedianOptions::kernel, "window size in pixels").OneOf({3, 5})
        .Bool("fill_holes", &MedianOptions::fill_holes,
              "give NaN pixels the median of their valid neighbours");
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Returns the filtered map (CV_32FC1, same size as `disparity`).
cv::Mat MedianFilter(const MedianOptions& options, const cv::Mat& disparity);

// Stage "median": reads and writes disparity.
class MedianStage : public RegisteredStage<MedianStage, MedianOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "median", StageKind::kRefinement,
      "NaN-aware 3x3 or 5x5 median filter"};
  explicit MedianStage(const MedianOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  MedianOptions options_;
};

}  // namespace stereo::refine
