// Image-guided weighted median filter (as used after WTA / hole filling, e.g. Ma et al. 2013).
//
// For pixel p, every valid neighbour q in the (2 radius + 1)^2 window (clipped to the image) gets
//   w(q) = exp(-|I(p) - I(q)|^2 / (2 sigma_color^2) - |p - q|^2 / (2 sigma_space^2))
// with |I(p) - I(q)|^2 the squared Euclidean colour distance in the left image (8-bit scale).
// The output is the weighted median: sort the (d, w) pairs by d (then w), accumulate the weights
// in double in that order, and take the first d whose cumulative weight reaches half the total.
// A window without valid values gives NaN; a NaN centre stays NaN unless fill_holes = true.
// (A valid centre has weight 1, so the total is never 0 there; if every weight of a filled hole
// underflows to 0, the smallest neighbour value is taken.)
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct WeightedMedianOptions {
  int radius = 4;  // see Schema()
  float sigma_color = 10.0f;
  float sigma_space = 4.0f;
  bool fill_holes = false;
  static OptionsSchema<WeightedMedianOptions> Schema() {
    return OptionsSchema<WeightedMedianOptions>()
        .Int("r", &WeightedMedianOptions::radius, "half window in pixels").Range(1, 20)
        .Float("sigma_color", &WeightedMedianOptions::sigma_color, "colour-similarity scale, 8-bit units")
        .Above(0)
        .Float("sigma_space", &WeightedMedianOptions::sigma_space, "spatial scale in pixels").Above(0)
        .Bool("fill_holes", &WeightedMedianOptions::fill_holes,
              "give NaN pixels the weighted median of their valid neighbours");
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Returns the filtered map. `guide` is CV_32FC1 or CV_32FC3 of the disparity's size.
cv::Mat WeightedMedianFilter(const WeightedMedianOptions& options, const cv::Mat& guide,
                             const cv::Mat& disparity);

// Stage "weighted_median": reads and writes disparity, guided by the left image.
class WeightedMedianStage : public RegisteredStage<WeightedMedianStage, WeightedMedianOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "weighted_median", StageKind::kRefinement,
      "weighted median guided by colour similarity and distance"};
  explicit WeightedMedianStage(const WeightedMedianOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  WeightedMedianOptions options_;
};

}  // namespace stereo::refine
