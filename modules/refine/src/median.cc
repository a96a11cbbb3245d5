#include "stereo/refine/median.h"

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cstdint>
#include <utility>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::refine {

namespace {

#if defined(__AVX2__)
// A selection network for the median of n <= 32 values: Batcher's odd-even merge sort of 32
// inputs, with the inputs >= n taken as +inf (so comparators touching them are no-ops and
// dropped), then pruned backwards to the comparators that can move a value into position n / 2.
// Min and max are exact, so the median equals the one nth_element picks.
struct Network {
  int size = 0;
  int8_t lo[256] = {}, hi[256] = {};
};

constexpr Network MedianNetwork(int n) {
  Network all;
  constexpr int kInputs = 32;
  for (int p = 1; p < kInputs; p <<= 1) {
    for (int k = p; k >= 1; k >>= 1) {
      for (int j = k % p; j + k < kInputs; j += 2 * k) {
        for (int i = 0; i < k && i + j + k < kInputs; ++i) {
          if ((i + j) / (2 * p) == (i + j + k) / (2 * p) && i + j + k < n) {
            all.lo[all.size] = static_cast<int8_t>(i + j);
            all.hi[all.size] = static_cast<int8_t>(i + j + k);
            ++all.size;
          }
        }
      }
    }
  }
  bool needed[kInputs] = {};
  needed[n / 2] = true;
  bool keep[256] = {};
  int kept = 0;
  for (int c = all.size - 1; c >= 0; --c) {
    if (needed[all.lo[c]] || needed[all.hi[c]]) {
      keep[c] = true;
      needed[all.lo[c]] = needed[all.hi[c]] = true;
      ++kept;
    }
  }
  Network pruned;
  for (int c = 0; c < all.size; ++c) {
    if (!keep[c]) continue;
    pruned.lo[pruned.size] = all.lo[c];
    pruned.hi[pruned.size] = all.hi[c];
    ++pruned.size;
  }
  return pruned;
}

template <int N>
struct MedianOf {
  static constexpr Network kNet = MedianNetwork(N);
  template <size_t... I>
  static void Apply(__m256* v, std::index_sequence<I...>) {
    ((Compare<kNet.lo[I], kNet.hi[I]>(v)), ...);
  }
  template <int A, int B>
  static void Compare(__m256* v) {
    const __m256 a = v[A], b = v[B];
    v[A] = _mm256_min_ps(a, b);
    v[B] = _mm256_max_ps(a, b);
  }
  static __m256 Run(__m256* v) {
    Apply(v, std::make_index_sequence<kNet.size>());
    return v[N / 2];
  }
};

// Medians of the 8 pixels (x0..x0+7, y) whose K x K windows lie inside the image; false (and
// nothing written) when any window value is NaN or infinite, which the scalar path handles.
template <int K>
bool MedianBlock8(const cv::Mat& disparity, int x0, int y, float* out) {
  constexpr int r = K / 2, n = K * K;
  __m256 v[n];
  __m256 finite = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  for (int dy = 0; dy < K; ++dy) {
    const float* row = disparity.ptr<float>(y - r + dy) + x0 - r;
    for (int dx = 0; dx < K; ++dx) {
      const __m256 value = _mm256_loadu_ps(row + dx);
      v[dy * K + dx] = value;
      // value - value is 0 for finite values, NaN for NaN and +-inf.
      finite = _mm256_and_ps(finite, _mm256_cmp_ps(_mm256_sub_ps(value, value),
                                                   _mm256_setzero_ps(), _CMP_EQ_OQ));
    }
  }
  if (_mm256_movemask_ps(finite) != 0xFF) return false;
  _mm256_storeu_ps(out, MedianOf<n>::Run(v));
  return true;
}
#endif

}  // namespace

cv::Mat MedianFilter(const MedianOptions& options, const cv::Mat& disparity) {
  ThrowIfInvalid(options, "median");
  internal::CheckDisparityMat(disparity, "median", "disparity");
  const int width = disparity.cols, height = disparity.rows, r = options.kernel / 2;
  cv::Mat out(height, width, CV_32FC1);
  // Median of the valid values of pixel (x, y)'s window clipped to the image, NaN if none.
  auto median_at = [&](int x, int y, float* values) {
    const float center = disparity.ptr<float>(y)[x];
    if (!options.fill_holes && !DisparityMap::IsValid(center)) return DisparityMap::kInvalid;
    int n = 0;
    for (int yy = std::max(0, y - r); yy <= std::min(height - 1, y + r); ++yy) {
      const float* row = disparity.ptr<float>(yy);
      for (int xx = std::max(0, x - r); xx <= std::min(width - 1, x + r); ++xx) {
        if (DisparityMap::IsValid(row[xx])) values[n++] = row[xx];
      }
    }
    if (n == 0) return DisparityMap::kInvalid;
    float* mid = values + n / 2;
    std::nth_element(values, mid, values + n);
    if (n % 2 == 1) return *mid;
    const float below = *std::max_element(values, mid);
    return (below + *mid) / 2.0f;
  };
  ParallelFor(0, height, internal::kRowGrain, [&](int y_begin, int y_end) {
    float values[25];
    for (int y = y_begin; y < y_end; ++y) {
      float* out_row = out.ptr<float>(y);
      int x = 0;
#if defined(__AVX2__)
      if (y >= r && y + r < height) {
        // Windows inside the image with all K*K values finite: 8 pixels per selection network
        // (the same median: every value counts, n = K*K is odd). Other blocks go pixel by pixel.
        for (; x < r; ++x) out_row[x] = median_at(x, y, values);
        for (; x + 8 + r <= width; x += 8) {
          const bool done = r == 1 ? MedianBlock8<3>(disparity, x, y, out_row + x)
                                   : MedianBlock8<5>(disparity, x, y, out_row + x);
          if (!done) {
            for (int i = x; i < x + 8; ++i) out_row[i] = median_at(i, y, values);
          }
        }
      }
#endif
      for (; x < width; ++x) out_row[x] = median_at(x, y, values);
    }
  });
  return out;
}

void MedianStage::Run(const Context&, StereoFrame* frame) const {
  frame->disparity.values = MedianFilter(options_, frame->disparity.values);
}

}  // namespace stereo::refine
