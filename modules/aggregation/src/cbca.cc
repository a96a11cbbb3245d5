// Cross-based aggregation with prefix sums. One pass = two stages over the whole volume:
//   stage 1 sums every cell's own segment (horizontal or vertical) into a float volume of sums
//           plus a uint16 volume of summed weights;
//   stage 2 sums those over the other direction's segment of the pixel and normalises.
// Horizontal segments use row prefix sums (one row of W x D doubles per worker), vertical ones
// column prefix sums over blocks of kColumnBlock columns (H x block x D doubles per worker).
#include "stereo/aggregation/cbca.h"

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <vector>

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool CbcaOptions::IsValid(std::string* error) const {
  if (!arms().IsValid(error)) return false;
  if (iterations < 1 || iterations > 16) {
    *error = "iterations must be in 1..16, got " + std::to_string(iterations);
    return false;
  }
  return true;
}

CrossArmOptions CbcaOptions::arms() const {
  CrossArmOptions a;
  a.l1 = l1;
  a.l2 = l2;
  a.tau1 = tau1;
  a.tau2 = tau2;
  return a;
}

namespace {

constexpr int kRowGrain = 4;
constexpr int kColumnBlock = 8;

struct Arms {
  CrossArms left, right;
  bool use_right = false;
  int width = 0, dmin = 0;
  // Arm of pixel (x, y) at disparity index k, intersected with the right pixel's when enabled.
  int Get(const cv::Mat& l, const cv::Mat& r, int y, int x, int k) const {
    int a = l.at<int16_t>(y, x);
    const int xr = x - dmin - k;
    if (use_right && xr >= 0 && xr < width) a = std::min<int>(a, r.at<int16_t>(y, xr));
    return a;
  }
};

struct Sums {
  std::vector<float> value;     // W x H x D, same layout as the volume
  std::vector<uint16_t> weight;  // summed weights
};

// Stage over horizontal segments: dst(p) = sum of src over p's horizontal segment.
template <typename GetW>
void HorizontalStage(int w, int h, int nd, const float* src, const GetW& src_weight,
                     const Arms& arms, float* dst_value, uint16_t* dst_weight, float* normalised,
                     uint8_t* normalised_weight) {
  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    std::vector<double> prefix(static_cast<size_t>(w + 1) * nd);
    std::vector<int32_t> prefix_w(static_cast<size_t>(w + 1) * nd);
    for (int y = y0; y < y1; ++y) {
      const size_t row = static_cast<size_t>(y) * w * nd;
      std::fill(prefix.begin(), prefix.begin() + nd, 0.0);
      std::fill(prefix_w.begin(), prefix_w.begin() + nd, 0);
      for (int x = 0; x < w; ++x) {
        for (int k = 0; k < nd; ++k) {
          const size_t i = row + static_cast<size_t>(x) * nd + k;
          const int wt = src_weight(i);
          prefix[(x + 1) * nd + k] = prefix[x * nd + k] + (wt ? static_cast<double>(src[i]) : 0.0);
          prefix_w[(x + 1) * nd + k] = prefix_w[x * nd + k] + wt;
        }
      }
      for (int x = 0; x < w; ++x) {
        for (int k = 0; k < nd; ++k) {
          const int a = x - arms.Get(arms.left.left, arms.right.left, y, x, k);
          const int b = x + arms.Get(arms.left.right, arms.right.right, y, x, k) + 1;
          const size_t i = row + static_cast<size_t>(x) * nd + k;
          const double s = prefix[b * nd + k] - prefix[a * nd + k];
          const int32_t c = prefix_w[b * nd + k] - prefix_w[a * nd + k];
          if (normalised != nullptr) {
            normalised[i] = c > 0 ? static_cast<float>(s / c) : FLT_MAX;
            normalised_weight[i] = c > 0;
          } else {
            dst_value[i] = static_cast<float>(s);
            dst_weight[i] = static_cast<uint16_t>(c);
          }
        }
      }
    }
  });
}

// Stage over vertical segments, the same with columns.
template <typename GetW>
void VerticalStage(int w, int h, int nd, const float* src, const GetW& src_weight,
                   const Arms& arms, float* dst_value, uint16_t* dst_weight, float* normalised,
                   uint8_t* normalised_weight) {
  const int num_blocks = (w + kColumnBlock - 1) / kColumnBlock;
  ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
    std::vector<double> prefix(static_cast<size_t>(h + 1) * kColumnBlock * nd);
    std::vector<int32_t> prefix_w(prefix.size());
    for (int block = b0; block < b1; ++block) {
      const int x0 = block * kColumnBlock, x1 = std::min(w, x0 + kColumnBlock);
      const size_t cells = static_cast<size_t>(x1 - x0) * nd;  // per prefix row
      std::fill(prefix.begin(), prefix.begin() + cells, 0.0);
      std::fill(prefix_w.begin(), prefix_w.begin() + cells, 0);
      for (int y = 0; y < h; ++y) {
        const size_t base = (static_cast<size_t>(y) * w + x0) * nd;
        for (size_t c = 0; c < cells; ++c) {
          const int wt = src_weight(base + c);
          prefix[(y + 1) * cells + c] = prefix[y * cells + c] + (wt ? static_cast<double>(src[base + c]) : 0.0);
          prefix_w[(y + 1) * cells + c] = prefix_w[y * cells + c] + wt;
        }
      }
      for (int y = 0; y < h; ++y) {
        for (int x = x0; x < x1; ++x) {
          for (int k = 0; k < nd; ++k) {
            const int a = y - arms.Get(arms.left.up, arms.right.up, y, x, k);
            const int b = y + arms.Get(arms.left.down, arms.right.down, y, x, k) + 1;
            const size_t c = static_cast<size_t>(x - x0) * nd + k;
            const size_t i = (static_cast<size_t>(y) * w + x) * nd + k;
            const double s = prefix[b * cells + c] - prefix[a * cells + c];
            const int32_t n = prefix_w[b * cells + c] - prefix_w[a * cells + c];
            if (normalised != nullptr) {
              normalised[i] = n > 0 ? static_cast<float>(s / n) : FLT_MAX;
              normalised_weight[i] = n > 0;
            } else {
              dst_value[i] = static_cast<float>(s);
              dst_weight[i] = static_cast<uint16_t>(n);
            }
          }
        }
      }
    }
  });
}

}  // namespace

void AggregateCbca(const Context& context, const CostVolume& in, const Image& left,
                   const Image& right, const CbcaOptions& options, CostVolume* out) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("cbca: " + error);
  if (in.empty()) throw InvalidArgument("cbca: the input cost volume is empty");
  if (out == &in) throw InvalidArgument("cbca: the output volume must not be the input volume");
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  if (left.width() != w || left.height() != h ||
      (options.use_right && (right.width() != w || right.height() != h))) {
    throw InvalidArgument("cbca: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h));
  }
  if (2 * options.l1 + 1 > 65535) throw InvalidArgument("cbca: l1 too large");
  const size_t cells = in.num_elements();
  CheckMemoryBudget(context, cells * (sizeof(float) * 2 + sizeof(uint16_t) + sizeof(uint8_t)),
                    "cbca buffers for " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " (2 float volumes, weights)");
  Arms arms;
  arms.left = ComputeCrossArms(left, options.arms());
  arms.use_right = options.use_right;
  if (options.use_right) arms.right = ComputeCrossArms(right, options.arms());
  arms.width = w;
  arms.dmin = in.min_disparity();

  out->Reset(w, h, in.min_disparity(), nd, CostType::kF32, in.polarity());
  float* cur = out->data<float>();
  std::vector<uint8_t> cur_w(cells);
  // Input -> float values and 0/1 weights (non-computable cells weigh 0).
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    ParallelFor(0, h, 16, [&](int y0, int y1) {
      for (size_t i = static_cast<size_t>(y0) * w * nd; i < static_cast<size_t>(y1) * w * nd; ++i) {
        const bool ok = internal::Computable(src[i], worst);
        cur[i] = ok ? static_cast<float>(src[i]) : FLT_MAX;
        cur_w[i] = ok;
      }
    });
  });
  Sums tmp;
  tmp.value.resize(cells);
  tmp.weight.resize(cells);
  const auto w_cur = [&](size_t i) { return static_cast<int>(cur_w[i]); };
  const auto w_tmp = [&](size_t i) { return static_cast<int>(tmp.weight[i]); };
  for (int it = 0; it < options.iterations; ++it) {
    // Stage 1 adds values of weight 0/1; stage 2 adds stage-1 sums and their counts, so the
    // quotient is the mean over all computable cells of the cross-shaped support.
    if (it % 2 == 0) {
      HorizontalStage(w, h, nd, cur, w_cur, arms, tmp.value.data(), tmp.weight.data(), nullptr, nullptr);
      VerticalStage(w, h, nd, tmp.value.data(), w_tmp, arms, nullptr, nullptr, cur, cur_w.data());
    } else {
      VerticalStage(w, h, nd, cur, w_cur, arms, tmp.value.data(), tmp.weight.data(), nullptr, nullptr);
      HorizontalStage(w, h, nd, tmp.value.data(), w_tmp, arms, nullptr, nullptr, cur, cur_w.data());
    }
  }
  if (in.polarity() == Polarity::kSimilarity) {
    // FLT_MAX marks empty supports; the float similarity worst value is lowest().
    for (size_t i = 0; i < cells; ++i) {
      if (!cur_w[i]) cur[i] = -FLT_MAX;
    }
  }
}

void CbcaStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AggregateCbca(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
