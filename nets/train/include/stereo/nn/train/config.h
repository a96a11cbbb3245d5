// `stereo train` configuration: one YAML / JSON file read by the toolkit's strict reader
// (stereo/core/spec.h: unknown keys, wrong types and out-of-range values are errors naming
// 'file':LINE:COL). Every field has a default; only `model` and `train_data` are required.
//
//   model: "lac_gwcnet(refine=dsr)"   # a learned stage spec or preset; weights=W.safetensors
//                                      # starts from those weights (fine-tuning)
//   max_disp: 192                      # overrides the spec's maxdisp; valid GT is 0 < gt < max_disp
//   seed: 0
//   iterations: 1000                   # optimiser steps; or `epochs: 10` (passes over train_data)
//   batch_size: 1                      # samples per forward pass on each process (BN statistics)
//   accumulation: 1                    # forward passes per optimiser step on each process
//   crop: [512, 256]                   # random crop width, height (multiples of 16)
//   augment: {color_jitter: 0.0, asymmetric_gain: 0.0, vertical_flip: false}
//   optimizer: {lr: 0.001, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0}
//   schedule: {type: multistep, milestones: [200], gamma: 0.1}   # constant | step | multistep, in epochs
//   loss: {head_weights: [0.5, 0.7, 1.0], refined_weight: 1.0, mu: 0.1, laplace_scale: 2.0, margin: 0.2}
//   train_data:                        # a list of sources, concatenated in order
//     - synthetic: {count: 64, width: 128, height: 64, max_disparity: 12, seed: 1}
//     - scenes: {path: ../shared/data, include: [sceneflow], exclude: [], split: all, val_every: 0}
//     - scenes: {path: ../shared/data, split_file: datasets/splits/preset_tuning.txt, split: train}
//   val_data: [...]                    # same form; validated on centre crops of val_crop
//   val_crop: [512, 256]
//   val_interval: 0                    # iterations between validations (0: never)
//   checkpoint_interval: 0             # iterations between checkpoints (0: only the final one)
//   log_interval: 1                    # iterations between CSV rows
//   recompute: true                    # gradient checkpointing: same results, far lower peak
//                                      # memory, about a third more time per step
//
// The global batch of one step is batch_size * accumulation * (number of processes). Its sample
// j is micro-batch j / batch_size; process r computes micro-batches [r * accumulation,
// (r + 1) * accumulation). Hence `mpirun -np 2` with accumulation 1 computes exactly what one
// process computes with accumulation 2 (see trainer.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace stereo::nn::train {

// One data source of a list (train_data / val_data).
struct DataSourceConfig {
  enum class Kind { kSynthetic, kScenes };
  Kind kind = Kind::kSynthetic;
  // synthetic: `count` pairs from the generator (datasets/synthetic.h), pair i with seed seed + i;
  // 3-channel, real-valued GT with slanted surfaces, every pixel valid.
  int count = 16;              // 1..100000
  int width = 128;             // >= 16
  int height = 64;             // >= 16
  float max_disparity = 12.0f; // foreground disparities up to this, > 1
  int num_objects = 4;         // 0..16
  float noise = 1.0f;          // Gaussian noise sigma in 8-bit units, >= 0
  uint64_t seed = 1;
  // scenes: every scene DiscoverScenes finds under `path` whose name contains one of `include`
  // (all when empty) and none of `exclude`, and that has ground truth. split: all | train | val;
  // with val_every = k > 0 every k-th scene (sorted by name, starting with the first) is "val",
  // the others "train".
  std::string path;
  std::vector<std::string> include, exclude;
  std::string split = "all";
  int val_every = 0;
  // split_file: a file of "LABEL SCENE" lines (datasets/splits/preset_tuning.txt); the source
  // then keeps the scenes labelled `split` (e.g. train), matched by exact name. Relative paths
  // are taken from the working directory, like `path`.
  std::string split_file;
};

struct TrainConfig {
  std::string source;          // the file it was read from (messages)
  std::string model = "";      // learned stage spec text, required
  int max_disp = 0;            // 0: the spec's own (or its default)
  uint64_t seed = 0;
  int64_t iterations = 0;      // > 0, or derived from epochs
  double epochs = 0.0;         // > 0 when iterations is 0
  int batch_size = 1;          // 1..64
  int accumulation = 1;        // 1..1024
  int crop_width = 512, crop_height = 256;  // multiples of 16, >= 16
  // Augmentation (all off by default). color_jitter c: brightness and contrast factors drawn
  // from [1 - c, 1 + c] and applied to both images; asymmetric_gain a: the right image's channels
  // get their own extra factor from [1 - a, 1 + a]; vertical_flip: both images and GT flipped
  // upside down with probability 0.5 (rows stay rectified).
  double color_jitter = 0.0, asymmetric_gain = 0.0;  // 0..1
  bool vertical_flip = false;
  // Adam (torch.optim.Adam).
  double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 0.0;
  // Learning rate schedule, by epoch (fractional epochs floor): constant, step (lr * gamma ^
  // floor(epoch / step_size)), multistep (lr * gamma ^ milestones passed).
  std::string schedule = "constant";
  int step_size = 1;
  std::vector<int> milestones;
  double gamma = 0.1;
  // Loss (models/lac_loss.h).
  std::vector<double> head_weights{0.5, 0.7, 1.0};
  double refined_weight = 1.0, mu = 0.1, laplace_scale = 2.0;
  double margin = 0.2;         // learned_cost hinge margin on cosine similarities, 0..2
  std::vector<DataSourceConfig> train_data, val_data;
  int val_crop_width = 512, val_crop_height = 256;
  int64_t val_interval = 0, checkpoint_interval = 0, log_interval = 1;
  // Recompute the network's segments in the backward sweep instead of keeping their activations
  // (LacGwcNet::set_recompute): bit-identical weights either way.
  bool recompute = true;

  bool IsValid(std::string* error) const;
};

// Reads a .yaml / .yml / .json file. Throws IoError (unreadable), InvalidArgument (extension)
// or FormatError "'file':LINE:COL: ..." for syntax errors, unknown keys, wrong types and values
// out of range, and for a config that fails IsValid (positioned at the file start).
TrainConfig LoadTrainConfig(const std::string& path);
// The same from text (`path` names it in messages; its extension picks the syntax).
TrainConfig ParseTrainConfig(const std::string& text, const std::string& path);

}  // namespace stereo::nn::train
