#include "stereo/nn/train/data.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "stereo/base/error.h"
#include "stereo/datasets/dataset.h"
#include "stereo/datasets/synthetic.h"

namespace stereo::nn::train {
namespace {

constexpr float kMean[3] = {0.485f, 0.456f, 0.406f};
constexpr float kStd[3] = {0.229f, 0.224f, 0.225f};

// Image (float BGR or gray on the 8-bit scale) -> interleaved RGB floats.
std::vector<float> ToRgb(const Image& image) {
  const cv::Mat& m = image.pixels;
  std::vector<float> out(static_cast<size_t>(m.rows) * m.cols * 3);
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) {
      float* o = &out[(static_cast<size_t>(y) * m.cols + x) * 3];
      if (m.channels() == 3) {
        const cv::Vec3f& p = m.at<cv::Vec3f>(y, x);
        o[0] = p[2], o[1] = p[1], o[2] = p[0];
      } else {
        o[0] = o[1] = o[2] = m.at<float>(y, x);
      }
    }
  }
  return out;
}

std::vector<float> ToGt(const DisparityMap& gt) {
  const cv::Mat& m = gt.values;
  std::vector<float> out(static_cast<size_t>(m.rows) * m.cols);
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) {
      const float v = m.at<float>(y, x);
      out[static_cast<size_t>(y) * m.cols + x] = std::isfinite(v) && v > 0.0f ? v : 0.0f;
    }
  }
  return out;
}

// The scenes labelled `label` in a split file of "LABEL SCENE" lines ('#' starts a comment).
std::set<std::string> ReadSplitFile(const std::string& path, const std::string& label) {
  std::ifstream in(path);
  if (!in) throw IoError("cannot open split file '" + path + "'");
  std::set<std::string> scenes, labels;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream words(line);
    std::string tag, scene, extra;
    if (!(words >> tag)) continue;
    if (!(words >> scene) || (words >> extra)) {
      throw FormatError("'" + path + "':" + std::to_string(number) + ": expected \"LABEL SCENE\"");
    }
    labels.insert(tag);
    if (tag == label) scenes.insert(scene);
  }
  if (scenes.empty()) {
    std::string known;
    for (const auto& l : labels) known += (known.empty() ? "" : ", ") + l;
    throw InvalidArgument("split file '" + path + "' has no scene labelled '" + label + "' (labels: " + known + ")");
  }
  return scenes;
}

bool Contains(const std::string& s, const std::vector<std::string>& words) {
  for (const auto& w : words) if (s.find(w) != std::string::npos) return true;
  return false;
}

// Writes sample `b` of a batch: crop (x0, y0) of `pair`, augmented, preprocessed.
struct SampleDraw {
  int x0 = 0, y0 = 0;
  float brightness = 1, contrast = 1, gain[3] = {1, 1, 1};
  bool flip = false;
};

void WriteSample(const Pair& pair, const SampleDraw& d, int w, int h, int b, Batch* batch) {
  float* l = batch->left.data<float>() + static_cast<size_t>(b) * 3 * w * h;
  float* r = batch->right.data<float>() + static_cast<size_t>(b) * 3 * w * h;
  float* g = batch->gt.data<float>() + static_cast<size_t>(b) * w * h;
  const size_t plane = static_cast<size_t>(w) * h;
  // Contrast pivots around the mean gray level of the left crop (both images use the same).
  double mean = 0.0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float* p = &pair.left[(static_cast<size_t>(d.y0 + y) * pair.width + d.x0 + x) * 3];
      mean += (p[0] + p[1] + p[2]) / 3.0;
    }
  }
  const float pivot = static_cast<float>(mean / plane);
  for (int y = 0; y < h; ++y) {
    const int sy = d.flip ? d.y0 + h - 1 - y : d.y0 + y;
    for (int x = 0; x < w; ++x) {
      const size_t src = static_cast<size_t>(sy) * pair.width + d.x0 + x;
      const size_t dst = static_cast<size_t>(y) * w + x;
      g[dst] = pair.gt[src];
      for (int c = 0; c < 3; ++c) {
        float lv = ((pair.left[src * 3 + c] - pivot) * d.contrast + pivot) * d.brightness;
        float rv = ((pair.right[src * 3 + c] - pivot) * d.contrast + pivot) * d.brightness * d.gain[c];
        lv = std::min(255.0f, std::max(0.0f, lv));
        rv = std::min(255.0f, std::max(0.0f, rv));
        l[c * plane + dst] = (lv / 255.0f - kMean[c]) / kStd[c];
        r[c * plane + dst] = (rv / 255.0f - kMean[c]) / kStd[c];
      }
    }
  }
}

Batch EmptyBatch(int n, int w, int h) {
  Batch b;
  b.left = Tensor::Empty({n, 3, h, w});
  b.right = Tensor::Empty({n, 3, h, w});
  b.gt = Tensor::Empty({n, h, w});
  return b;
}

}  // namespace

uint64_t HashRandom(uint64_t seed, uint64_t stream, uint64_t k) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull ^ (stream + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull ^
               (k + 0x1D8E4E27C47D124Full) * 0x94D049BB133111EBull;
  for (int i = 0; i < 2; ++i) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
  }
  return z;
}

double HashUniform(uint64_t seed, uint64_t stream, uint64_t k) {
  return static_cast<double>(HashRandom(seed, stream, k) >> 11) * (1.0 / 9007199254740992.0);
}

std::vector<int64_t> EpochOrder(uint64_t seed, int64_t epoch, size_t n) {
  std::vector<int64_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = static_cast<int64_t>(i);
  for (size_t i = n; i > 1; --i) {
    const uint64_t j = HashRandom(seed, 100 + static_cast<uint64_t>(epoch), i) % i;
    std::swap(order[i - 1], order[j]);
  }
  return order;
}

PairSet::PairSet(const std::vector<DataSourceConfig>& sources, int min_width, int min_height)
    : min_width_(min_width), min_height_(min_height) {
  for (size_t s = 0; s < sources.size(); ++s) {
    const DataSourceConfig& src = sources[s];
    const size_t before = entries_.size();
    if (src.kind == DataSourceConfig::Kind::kSynthetic) {
      if (src.width < min_width || src.height < min_height) {
        throw InvalidArgument("synthetic source " + std::to_string(s) + ": pairs of " + std::to_string(src.width) +
                              "x" + std::to_string(src.height) + " are smaller than the crop " +
                              std::to_string(min_width) + "x" + std::to_string(min_height));
      }
      for (int i = 0; i < src.count; ++i) {
        Entry e;
        e.name = "synthetic/" + std::to_string(src.seed + static_cast<uint64_t>(i));
        e.source = src;
        e.index = i;
        entries_.push_back(e);
      }
    } else {
      const std::vector<datasets::SceneRef> refs = datasets::DiscoverScenes(src.path);
      const std::set<std::string> listed =
          src.split_file.empty() ? std::set<std::string>() : ReadSplitFile(src.split_file, src.split);
      int k = 0;
      for (const auto& ref : refs) {
        if (ref.ground_truth.empty()) continue;
        if (!src.include.empty() && !Contains(ref.name, src.include)) continue;
        if (Contains(ref.name, src.exclude)) continue;
        if (!src.split_file.empty()) {
          if (!listed.count(ref.name)) continue;
        } else {
          const bool is_val = src.val_every > 0 && k % src.val_every == 0;
          ++k;
          if ((src.split == "train" && is_val) || (src.split == "val" && !is_val)) continue;
        }
        Entry e;
        e.name = ref.name;
        e.source = src;
        e.scene_root = src.path;
        entries_.push_back(e);
      }
    }
    if (entries_.size() == before) {
      throw InvalidArgument("data source " + std::to_string(s) +
                            (src.kind == DataSourceConfig::Kind::kScenes ? " ('" + src.path + "')" : std::string()) +
                            " yields no pair with ground truth (check include / exclude / split)");
    }
  }
}

const Pair& PairSet::Get(size_t i) {
  Entry& e = entries_.at(i);
  if (e.pair) return *e.pair;
  auto pair = std::make_shared<Pair>();
  pair->name = e.name;
  if (e.source.kind == DataSourceConfig::Kind::kSynthetic) {
    datasets::SyntheticOptions o;
    o.width = e.source.width;
    o.height = e.source.height;
    o.channels = 3;
    o.num_objects = e.source.num_objects;
    o.max_disparity = e.source.max_disparity;
    o.background_disparity = std::min(2.0f, e.source.max_disparity * 0.25f);
    o.background_slant = 0.01f;
    o.integer_disparities = false;
    o.noise_sigma = e.source.noise;
    o.seed = e.source.seed + static_cast<uint64_t>(e.index);
    const datasets::SyntheticPair p = datasets::MakeSyntheticPair(o);
    pair->width = o.width;
    pair->height = o.height;
    pair->left = ToRgb(p.left);
    pair->right = ToRgb(p.right);
    pair->gt = ToGt(p.ground_truth);
  } else {
    // Discovery again is cheap (paths only) and keeps Entry small.
    datasets::SceneRef found;
    bool ok = false;
    for (const auto& ref : datasets::DiscoverScenes(e.scene_root)) {
      if (ref.name == e.name) { found = ref; ok = true; break; }
    }
    if (!ok) throw IoError("scene '" + e.name + "' vanished from '" + e.scene_root + "'");
    const datasets::Scene scene = datasets::LoadScene(found);
    if (scene.left.pixels.cols < min_width_ || scene.left.pixels.rows < min_height_) {
      throw InvalidArgument("scene '" + e.name + "' (" + std::to_string(scene.left.pixels.cols) + "x" +
                            std::to_string(scene.left.pixels.rows) + ") is smaller than the crop " +
                            std::to_string(min_width_) + "x" + std::to_string(min_height_));
    }
    pair->width = scene.left.pixels.cols;
    pair->height = scene.left.pixels.rows;
    pair->left = ToRgb(scene.left);
    pair->right = ToRgb(scene.right);
    pair->gt = ToGt(scene.ground_truth);
  }
  e.pair = pair;
  return *e.pair;
}

SampleStream::SampleStream(PairSet* pairs, uint64_t seed, int width, int height, const AugmentOptions& augment)
    : pairs_(pairs), seed_(seed), width_(width), height_(height), augment_(augment) {}

Batch SampleStream::Make(int64_t first, int count) {
  Batch batch = EmptyBatch(count, width_, height_);
  const int64_t n = static_cast<int64_t>(pairs_->size());
  for (int b = 0; b < count; ++b) {
    const int64_t k = first + b;
    const int64_t epoch = k / n;
    if (epoch != cached_epoch_) {
      order_ = EpochOrder(seed_, epoch, pairs_->size());
      cached_epoch_ = epoch;
    }
    const size_t index = static_cast<size_t>(order_[static_cast<size_t>(k % n)]);
    const Pair& pair = pairs_->Get(index);
    const uint64_t u = static_cast<uint64_t>(k);
    SampleDraw d;
    d.x0 = static_cast<int>(HashRandom(seed_, 1, u) % static_cast<uint64_t>(pair.width - width_ + 1));
    d.y0 = static_cast<int>(HashRandom(seed_, 2, u) % static_cast<uint64_t>(pair.height - height_ + 1));
    const double c = augment_.color_jitter, a = augment_.asymmetric_gain;
    d.brightness = static_cast<float>(1.0 + c * (2.0 * HashUniform(seed_, 3, u) - 1.0));
    d.contrast = static_cast<float>(1.0 + c * (2.0 * HashUniform(seed_, 4, u) - 1.0));
    for (int ch = 0; ch < 3; ++ch) d.gain[ch] = static_cast<float>(1.0 + a * (2.0 * HashUniform(seed_, 5 + ch, u) - 1.0));
    d.flip = augment_.vertical_flip && HashUniform(seed_, 8, u) < 0.5;
    WriteSample(pair, d, width_, height_, b, &batch);
    batch.names.push_back(pair.name);
  }
  return batch;
}

Batch MakeCentreCrop(PairSet* pairs, size_t i, int width, int height) {
  const Pair& pair = pairs->Get(i);
  Batch batch = EmptyBatch(1, width, height);
  SampleDraw d;
  d.x0 = (pair.width - width) / 2;
  d.y0 = (pair.height - height) / 2;
  WriteSample(pair, d, width, height, 0, &batch);
  batch.names.push_back(pair.name);
  return batch;
}

}  // namespace stereo::nn::train
