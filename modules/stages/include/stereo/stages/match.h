// The one-call API: a rectified pair in, a disparity map out, with the built-in stages.
//
//   #include "stereo/stages/match.h"
//   cv::Mat left = cv::imread("im0.png"), right = cv::imread("im1.png");
//   stereo::MatchOptions options;
//   options.max_disparity = 128;
//   stereo::DisparityMap d = stereo::Match(left, right, "sgm", options);  // NaN = invalid
//
// Match registers the built-in stages and presets itself (RegisterBuiltinStages), resolves
// `spec` like the CLI's -p (preset name, .yaml/.json file or text spec; empty = the default
// preset) and runs it once. For repeated calls on many pairs, build a Matcher once: it keeps its
// stages (and any weights they loaded) between calls. Everything else (custom stages, per-stage
// timings, cost volumes) is the Pipeline API of stereo/core/pipeline.h.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/core/image.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/spec.h"

namespace stereo {

struct MatchOptions {
  // Disparity search range [min_disparity, max_disparity), pixels; max is exclusive. Unset: the
  // spec's own min_disp / max_disp, else 0 and 64. min may be negative; max must exceed min.
  std::optional<int> min_disparity, max_disparity;
  // Worker threads, -1 = all cores, else >= 1 (results never depend on it).
  int num_threads = -1;
  // Budget for one stage's big buffers in bytes; 0 = no limit (see Context::max_memory_bytes).
  size_t max_memory_bytes = 0;
  // Safetensors weights for the spec's one learned stage (ApplyWeightsOption); empty = none or
  // the spec's own weights=FILE. A Matcher rebuilds its pipeline only when this file changes.
  std::string weights_path;
  // Called with the fraction done in [0, 1] while the pipeline runs (from the calling thread);
  // may be empty.
  std::function<void(double fraction)> progress;
  // A gray image paired with a colour one: true converts the colour one to gray (and sets
  // MatchReport::converted_to_gray); false rejects the pair.
  bool convert_mixed_channels = true;
  bool IsValid(std::string* error) const;
};

// What a match did besides the map (for notes and logs).
struct MatchReport {
  std::string spec;               // canonical text of the pipeline that ran
  int min_disparity = 0, max_disparity = 0;  // the range searched
  bool converted_to_gray = false;  // a colour input was converted to match a gray one
  std::vector<StageTiming> timings;
};

// A built pipeline for repeated matching. Not thread-safe: one Run at a time per Matcher.
class Matcher {
 public:
  // Throws SpecError / InvalidArgument for a bad spec (with the caret under the mistake).
  explicit Matcher(const std::string& spec = "", const std::string& weights_path = "");
  Matcher(Matcher&&) = default;
  Matcher& operator=(Matcher&&) = default;

  const PipelineSpec& spec() const { return spec_; }
  // Runs on canonical images (Image::FromMat / io::ReadImage). Throws InvalidArgument for bad
  // options, empty or mismatched images or a range wider than the image, and rethrows stage errors.
  DisparityMap Run(Image left, Image right, const MatchOptions& options = {},
                   MatchReport* report = nullptr);
  // cv::Mat inputs: CV_8U / CV_16U / CV_32F, 1, 3 (BGR) or 4 channels, as cv::imread gives them.
  DisparityMap Run(const cv::Mat& left, const cv::Mat& right, const MatchOptions& options = {},
                   MatchReport* report = nullptr);

 private:
  void Build(const std::string& weights_path);

  PipelineSpec resolved_;  // the spec as given (a preset expanded)
  PipelineSpec spec_;      // with the weights applied
  std::string weights_path_;
  Pipeline pipeline_;
};

// Matcher(spec).Run(left, right, options).
DisparityMap Match(const cv::Mat& left, const cv::Mat& right, const std::string& spec = "",
                   const MatchOptions& options = {});

// When one image is gray and the other colour, converts the colour one to gray and returns true;
// otherwise leaves both alone and returns false.
bool MatchChannels(Image* left, Image* right);

}  // namespace stereo
