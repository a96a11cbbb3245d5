// Training data: a list of stereo pairs with ground truth (synthetic generator and dataset
// scenes), random crops and augmentation, and the deterministic sample stream.
//
// Every random choice is a pure function of (seed, global sample number k): the pair
// (epoch k / N: a Fisher-Yates permutation seeded by (seed, epoch), position k % N), the crop
// offset, the jitter factors and the flip. So a run's data is fixed by the seed alone: resuming
// at step t, or splitting a step's samples across processes, gives the very same samples.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/tensor.h"
#include "stereo/nn/train/config.h"

namespace stereo::nn::train {

// One pair as float RGB (H x W x 3 interleaved, 8-bit scale 0..255) and GT in pixels (0 where
// unknown, the loss ignores gt <= 0).
struct Pair {
  std::string name;
  int width = 0, height = 0;
  std::vector<float> left, right;  // H * W * 3
  std::vector<float> gt;           // H * W
};

// The pairs of a source list, loaded lazily (synthetic pairs are generated on first use; scenes
// are read on first use) and cached.
class PairSet {
 public:
  // Resolves every source (scene discovery, filters, splits). Throws InvalidArgument naming the
  // source when it yields no pair, and when a pair is smaller than min_width x min_height.
  PairSet(const std::vector<DataSourceConfig>& sources, int min_width, int min_height);
  size_t size() const { return entries_.size(); }
  const std::string& name(size_t i) const { return entries_[i].name; }
  const Pair& Get(size_t i);  // loads on first use; throws IoError / FormatError for a bad file

 private:
  struct Entry {
    std::string name;
    DataSourceConfig source;
    int index = 0;            // synthetic: pair number within the source
    std::string scene_root;   // scenes: the discovery root and the scene name
    std::shared_ptr<Pair> pair;
  };
  std::vector<Entry> entries_;
  int min_width_, min_height_;
};

// A batch as the networks take it: N x 3 x H x W preprocessed (ImageNet mean / std on [0, 1]
// RGB), GT N x H x W (0 = unknown).
struct Batch {
  Tensor left, right, gt;
  std::vector<std::string> names;
};

struct AugmentOptions {
  double color_jitter = 0.0, asymmetric_gain = 0.0;
  bool vertical_flip = false;
};

// SplitMix64 over (seed, stream, k): the counter-based generator behind every random choice.
uint64_t HashRandom(uint64_t seed, uint64_t stream, uint64_t k);
// Uniform [0, 1) from HashRandom.
double HashUniform(uint64_t seed, uint64_t stream, uint64_t k);

// The sample order of one epoch: a permutation of 0..n-1 from (seed, epoch).
std::vector<int64_t> EpochOrder(uint64_t seed, int64_t epoch, size_t n);

// Builds training sample k of the stream: pair EpochOrder(seed, k / N)[k % N], a random
// width x height crop and the augmentation, all drawn from (seed, k).
class SampleStream {
 public:
  SampleStream(PairSet* pairs, uint64_t seed, int width, int height, const AugmentOptions& augment);
  // Samples k .. k + count - 1 as one batch.
  Batch Make(int64_t first, int count);
  size_t epoch_size() const { return pairs_->size(); }

 private:
  PairSet* pairs_;
  uint64_t seed_;
  int width_, height_;
  AugmentOptions augment_;
  int64_t cached_epoch_ = -1;
  std::vector<int64_t> order_;
};

// Validation pair i: the centred width x height crop (no augmentation), as a batch of one.
Batch MakeCentreCrop(PairSet* pairs, size_t i, int width, int height);

}  // namespace stereo::nn::train
