// Stage "learned_cost": the MC-CNN idea as an ordinary cost stage. A small CNN plus LSP on its
// features (nets/models/learned_cost_net.h) gives every pixel a unit descriptor; the cost of left
// pixel x at disparity d is
//     C(y, x, d) = 1 - <desc_L(y, x), desc_R(y, x - d)>        in [0, 2], float32, lower = better
// and WorstValue() where x - d falls outside the image. The volume (cost_bound 2) feeds sgm,
// cbca, box, wta and the refinement chain like any cost; the preset `hybrid` runs it in the sgm
// chain. Trained with `stereo train` (model: "learned_cost", a hinge loss on positive and
// negative disparities, nets/train).
//
// Weights: weights=FILE (safetensors, keys conv0.weight .. conv{layers-1}.bias), or, when empty,
// the weights compiled into the library (nets/stages/weights/learned_cost.safetensors, trained
// by configs/learned_cost.yaml; README "Hybrid pipelines"). The network is built and loaded on
// the first Run.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"
#include "stereo/nn/models/learned_cost_net.h"

namespace stereo::nn {

struct LearnedCostOptions {
  int layers = 4;                 // 3x3 conv layers, 2..8 (must match the weights)
  int channels = 64;              // channels per layer, 4..256 (must match the weights)
  std::string dilations = "1,2";  // LSP dilations on the features, "none" for none (each 1..16)
  float lsp_weight = 1.0f;        // weight of the LSP part of the descriptor, >= 0
  // Mix with Census: cost = (1 - cos) + census_weight * Hamming / bits, on the gray images with a
  // census_w x census_h window. 0 (the default) is the pure learned cost. Census keeps the exact
  // local order where the 9x9 learned descriptors are weak (large textureless areas, wide ranges).
  float census_weight = 0.0f;
  int census_w = 9, census_h = 7;
  std::string weights;            // safetensors file; empty = the embedded default weights
  bool IsValid(std::string* error) const;
  models::LearnedCostNetOptions ToModelOptions() const;  // throws InvalidArgument (bad dilations)
  static OptionsSchema<LearnedCostOptions> Schema();
};

// Unit descriptors of one image, pixel-major: values[(y * width + x) * channels + c].
struct LearnedDescriptors {
  int width = 0, height = 0, channels = 0;
  std::vector<float> values;
};

// Runs `net` (no gradient) on a canonical image and transposes its output to pixel-major.
LearnedDescriptors ComputeLearnedDescriptors(models::LearnedCostNet& net, const Image& image);

// C(y, x, k) = 1 - <left(y, x), right(y, x - min_disparity - k)> for k in [0, num_disparities),
// WorstValue() outside the right image. Thread-count independent. Throws InvalidArgument on
// mismatched descriptors or an empty range, ResourceError over the memory budget.
void LearnedCostVolume(const Context& context, const LearnedDescriptors& left, const LearnedDescriptors& right,
                       int min_disparity, int num_disparities, CostVolume* cost);

// Adds weight * Hamming / bits of the census_w x census_h Census of the gray images to a learned
// volume (out-of-image cells keep the worst value); the cost bound grows by weight.
void AddCensusToLearnedCost(const Context& context, const Image& left, const Image& right, float weight,
                            int census_w, int census_h, CostVolume* cost);

// The embedded default weights (empty in a build without them).
const std::string& EmbeddedLearnedCostWeights();

// Builds the network of `options` and loads its weights (file or embedded); throws IoError /
// FormatError for the file, InvalidArgument listing keys that are missing or of the wrong shape.
std::unique_ptr<models::LearnedCostNet> LoadLearnedCostNet(const LearnedCostOptions& options);

class LearnedCostStage : public Stage {
 public:
  explicit LearnedCostStage(const LearnedCostOptions& options) : options_(options) {}
  std::string_view name() const override { return "learned_cost"; }
  StageKind kind() const override { return StageKind::kCost; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  models::LearnedCostNet& Network() const;  // built and loaded on first use (thread-safe)

  LearnedCostOptions options_;
  mutable std::mutex mutex_;
  mutable std::unique_ptr<models::LearnedCostNet> network_;
};

}  // namespace stereo::nn
