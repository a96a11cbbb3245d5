// LoadScene: reads a SceneRef's files and converts them to the toolkit's canonical forms.
#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "fs_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/datasets/dataset.h"

namespace stereo::datasets {
namespace {

using internal::Quote;

// 255 where the disparity is valid. (cv::compare must not be used for this: how it treats NaN
// differs between its SIMD and scalar paths.)
cv::Mat ValidMask(const DisparityMap& d) {
  cv::Mat valid(d.values.size(), CV_8UC1);
  for (int y = 0; y < valid.rows; ++y) {
    const float* row = d.values.ptr<float>(y);
    uint8_t* out = valid.ptr<uint8_t>(y);
    for (int x = 0; x < valid.cols; ++x) out[x] = DisparityMap::IsValid(row[x]) ? 255 : 0;
  }
  return valid;
}

std::string SizeText(const cv::Mat& m) { return std::to_string(m.cols) + "x" + std::to_string(m.rows); }

void CheckSize(const cv::Mat& m, const std::string& path, const SceneRef& ref, const cv::Mat& left) {
  if (m.size() != left.size()) {
    throw FormatError(Quote(path) + " is " + SizeText(m) + " but the left image " + Quote(ref.left) +
                      " of scene '" + ref.name + "' is " + SizeText(left));
  }
}

// An 8-bit mask as one gray channel (palette and RGB masks hold gray values).
cv::Mat ReadMask(const std::string& path) {
  const cv::Mat raw = io::ReadImageRaw(path);
  if (raw.depth() != CV_8U) throw FormatError(Quote(path) + ": a mask must be an 8-bit image");
  if (raw.channels() == 1) return raw;
  cv::Mat gray;
  cv::cvtColor(raw, gray, raw.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return gray;
}

// 255 where the encoding says "visible in both views", else 0.
cv::Mat DecodeNonOccluded(const SceneRef& ref) {
  switch (ref.mask_encoding) {
    case MaskEncoding::kMiddlebury2014: return ReadMask(ref.nonoccluded_mask) == 255;
    case MaskEncoding::kWhiteNonOccluded: return ReadMask(ref.nonoccluded_mask) >= 128;
    case MaskEncoding::kNonZeroOccluded: return ReadMask(ref.nonoccluded_mask) == 0;
    case MaskEncoding::kValidDisparity: break;  // LoadScene keeps the values too
    case MaskEncoding::kNone: break;
  }
  throw InvalidArgument("scene '" + ref.name + "': nonoccluded_mask " + Quote(ref.nonoccluded_mask) +
                        " is set but mask_encoding is kNone");
}

}  // namespace

Scene LoadScene(const SceneRef& ref) {
  if (ref.left.empty() || ref.right.empty()) {
    throw InvalidArgument("scene '" + ref.name + "': left and right image paths must both be set");
  }
  Scene scene;
  scene.ref = ref;
  scene.semantics = SemanticsOf(ref.kind);
  scene.left = io::ReadImage(ref.left);
  scene.right = io::ReadImage(ref.right);
  const cv::Mat& left = scene.left.pixels;
  CheckSize(scene.right.pixels, ref.right, ref, left);
  if (scene.left.channels() != scene.right.channels()) {
    throw FormatError("scene '" + ref.name + "': left " + Quote(ref.left) + " has " +
                      std::to_string(scene.left.channels()) + " channel(s) but right " + Quote(ref.right) +
                      " has " + std::to_string(scene.right.channels()));
  }
  if (!ref.ground_truth.empty()) {
    scene.ground_truth = io::ReadDisparity(ref.ground_truth, ref.gt_png_scale);
    CheckSize(scene.ground_truth.values, ref.ground_truth, ref, left);
  }
  if (!ref.ground_truth_right.empty()) {
    scene.ground_truth_right = io::ReadDisparity(ref.ground_truth_right, ref.gt_png_scale);
    CheckSize(scene.ground_truth_right.values, ref.ground_truth_right, ref, left);
  }
  if (!ref.evaluation_mask.empty() && !scene.ground_truth.empty()) {
    // Middlebury v2 all.png: the official evaluation ignores GT outside it (image borders).
    const cv::Mat evaluated = ReadMask(ref.evaluation_mask);
    CheckSize(evaluated, ref.evaluation_mask, ref, left);
    scene.ground_truth.values.setTo(DisparityMap::kInvalid, evaluated < 128);
  }
  if (!ref.nonoccluded_mask.empty()) {
    if (ref.mask_encoding == MaskEncoding::kValidDisparity) {
      scene.ground_truth_nonoccluded = io::ReadDisparity(ref.nonoccluded_mask);
      CheckSize(scene.ground_truth_nonoccluded.values, ref.nonoccluded_mask, ref, left);
      scene.nonoccluded = ValidMask(scene.ground_truth_nonoccluded);
    } else {
      scene.nonoccluded = DecodeNonOccluded(ref);
    }
    CheckSize(scene.nonoccluded, ref.nonoccluded_mask, ref, left);
    if (!scene.ground_truth.empty()) {
      scene.nonoccluded.setTo(0, ValidMask(scene.ground_truth) == 0);  // no GT: not non-occluded
    }
  }
  if (!ref.discontinuity_mask.empty()) {
    scene.discontinuities = ReadMask(ref.discontinuity_mask) == 255;
    CheckSize(scene.discontinuities, ref.discontinuity_mask, ref, left);
  }
  if (!ref.object_map.empty()) {
    scene.object_map = io::ReadImageRaw(ref.object_map);
    if (scene.object_map.type() != CV_8UC1) {
      throw FormatError(Quote(ref.object_map) + ": a KITTI object map must be a 1-channel 8-bit PNG");
    }
    CheckSize(scene.object_map, ref.object_map, ref, left);
  }
  scene.min_disparity = ref.min_disparity;
  scene.max_disparity = std::min(ref.max_disparity, ref.min_disparity + scene.left.width());
  if (scene.max_disparity <= scene.min_disparity) {
    throw InvalidArgument("scene '" + ref.name + "': empty disparity range [" + std::to_string(ref.min_disparity) +
                          ", " + std::to_string(ref.max_disparity) + ")");
  }
  return scene;
}

StereoFrame MakeFrame(const Scene& scene) {
  StereoFrame frame;
  frame.left = scene.left;
  frame.right = scene.right;
  frame.min_disparity = scene.min_disparity;
  frame.max_disparity = scene.max_disparity;
  return frame;
}

metrics::EvaluationMasks EvaluationMasksOf(const Scene& scene) {
  metrics::EvaluationMasks masks;
  masks.nonoccluded = scene.nonoccluded;
  masks.object_map = scene.object_map;
  masks.nonoccluded_ground_truth = scene.ground_truth_nonoccluded;
  return masks;
}

metrics::MetricsOptions MetricsOptionsOf(const Scene& scene) {
  metrics::MetricsOptions options;
  options.semantics = scene.semantics;
  if (scene.semantics == metrics::Semantics::kMiddlebury) {
    options.max_disparity = static_cast<float>(scene.max_disparity);
  }
  options.error_scale = static_cast<float>(scene.ref.full_resolution_scale);
  options.round_estimates = scene.ref.round_estimates;
  return options;
}

std::string BundledSampleDir() {
  if (internal::IsDir(STEREO_DATASETS_SOURCE_SAMPLE_DIR)) return STEREO_DATASETS_SOURCE_SAMPLE_DIR;
  return STEREO_DATASETS_INSTALL_SAMPLE_DIR;
}

}  // namespace stereo::datasets
