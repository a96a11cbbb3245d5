// Random volumes and images for the aggregation tests (fixed seeds).
#pragma once

#include <algorithm>
#include <random>

#include <opencv2/core.hpp>

#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"

namespace stereo::aggregation::testing {

// Costs uniform in [0, max_value]; a fraction of cells set to the worst value.
template <typename T>
CostVolume RandomVolume(int w, int h, int dmin, int nd, double max_value, unsigned seed,
                        double worst_fraction = 0.05, Polarity polarity = Polarity::kCost) {
  CostVolume v(w, h, dmin, nd, CostTypeOf<T>::value, polarity);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(0.0, max_value);
  std::bernoulli_distribution worst(worst_fraction);
  T* p = v.data<T>();
  for (size_t i = 0; i < v.num_elements(); ++i) {
    const double value = std::is_floating_point_v<T> ? dist(rng) : std::floor(dist(rng));
    p[i] = worst(rng) ? static_cast<T>(v.WorstValue()) : static_cast<T>(value);
  }
  return v;
}

// Blocky image with noise (1 or 3 channels), so colour-driven arms and penalties vary.
inline Image BlockyImage(int w, int h, int channels, unsigned seed, float noise = 4.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> n(-noise, noise);
  cv::Mat m(h, w, channels == 3 ? CV_32FC3 : CV_32FC1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < channels; ++c) {
        const float base = static_cast<float>(((x / 7 + 3 * (y / 5)) * (50 + 20 * c) + seed) % 256);
        m.ptr<float>(y)[x * channels + c] = std::clamp(base + n(rng), 0.0f, 255.0f);
      }
    }
  }
  Image image;
  image.pixels = m;
  return image;
}

}  // namespace stereo::aggregation::testing
