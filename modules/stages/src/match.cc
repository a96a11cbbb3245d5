#include "stereo/stages/match.h"

#include <utility>

#include "stereo/base/error.h"
#include "stereo/core/registry.h"
#include "stereo/stages/builtin.h"

namespace stereo {

bool MatchOptions::IsValid(std::string* error) const {
  if (num_threads == 0 || num_threads < -1) {
    *error = "num_threads must be -1 (all cores) or a positive count, got " + std::to_string(num_threads);
    return false;
  }
  if (min_disparity && max_disparity && *max_disparity <= *min_disparity) {
    *error = "disparity range [" + std::to_string(*min_disparity) + ", " + std::to_string(*max_disparity) +
             ") is empty: max_disparity (exclusive) must be greater than min_disparity";
    return false;
  }
  return true;
}

bool MatchChannels(Image* left, Image* right) {
  if (left->empty() || right->empty() || left->channels() == right->channels()) return false;
  if (left->channels() == 1 && right->channels() == 3) {
    right->pixels = right->Gray();
    return true;
  }
  if (left->channels() == 3 && right->channels() == 1) {
    left->pixels = left->Gray();
    return true;
  }
  return false;
}

Matcher::Matcher(const std::string& spec, const std::string& weights_path) {
  RegisterBuiltinStages();
  resolved_ = ResolvePipelineSpec(spec.empty() ? DefaultPresetName() : spec);
  Build(weights_path);
}

void Matcher::Build(const std::string& weights_path) {
  spec_ = ApplyWeightsOption(resolved_, weights_path, StageRegistry::Global());
  pipeline_ = BuildPipeline(spec_, StageRegistry::Global());
  weights_path_ = weights_path;
}

DisparityMap Matcher::Run(Image left, Image right, const MatchOptions& options, MatchReport* report) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("match options: " + error);
  StereoFrame frame;
  frame.min_disparity = options.min_disparity.value_or(spec_.min_disparity.value_or(0));
  frame.max_disparity = options.max_disparity.value_or(spec_.max_disparity.value_or(64));
  if (frame.max_disparity <= frame.min_disparity) {
    throw InvalidArgument("disparity range [" + std::to_string(frame.min_disparity) + ", " +
                          std::to_string(frame.max_disparity) +
                          ") is empty: max_disparity (exclusive) must be greater than min_disparity");
  }
  if (!options.weights_path.empty() && options.weights_path != weights_path_) Build(options.weights_path);
  const bool converted = options.convert_mixed_channels && MatchChannels(&left, &right);
  frame.left = std::move(left);
  frame.right = std::move(right);
  Context context;
  context.num_threads = options.num_threads;
  context.max_memory_bytes = options.max_memory_bytes;
  context.progress = options.progress;
  pipeline_.Run(context, &frame);
  if (frame.disparity.empty()) throw Error("pipeline '" + spec_.ToString() + "' left no disparity map");
  if (report != nullptr) {
    report->spec = spec_.ToString();
    report->min_disparity = frame.min_disparity;
    report->max_disparity = frame.max_disparity;
    report->converted_to_gray = converted;
    report->timings = pipeline_.timings();
  }
  return std::move(frame.disparity);
}

DisparityMap Matcher::Run(const cv::Mat& left, const cv::Mat& right, const MatchOptions& options,
                          MatchReport* report) {
  if (left.empty()) throw InvalidArgument("left image is empty");
  if (right.empty()) throw InvalidArgument("right image is empty");
  return Run(Image::FromMat(left, "left image"), Image::FromMat(right, "right image"), options, report);
}

DisparityMap Match(const cv::Mat& left, const cv::Mat& right, const std::string& spec,
                   const MatchOptions& options) {
  return Matcher(spec, options.weights_path).Run(left, right, options);
}

}  // namespace stereo
