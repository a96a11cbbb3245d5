#include "stereo/refine/interpolate.h"

#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/frame.h"
#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <limits>
#endif

namespace stereo::refine {
namespace {

constexpr int kDirections[16][2] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},   {0, 1},  {-1, 2},
                                    {-1, 1}, {-2, 1},  {-1, 0},  {-2, -1}, {-1, -1}, {-1, -2},
                                    {0, -1}, {1, -2},  {1, -1},  {2, -1}};

// Holes ahead at which a direction's candidate pass prefetches the source pixels.
constexpr int kHolesAhead = 16;

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_BEGIN

// Lanes of v that are holes (not finite, as !DisparityMap::IsValid), among `lanes`.
STEREO_TARGET_AVX512 inline __mmask16 HoleLanes(__m512 v, __mmask16 lanes) {
  return lanes & static_cast<__mmask16>(~_mm512_cmp_ps_mask(
                     _mm512_abs_ps(v), _mm512_set1_ps(std::numeric_limits<float>::infinity()), _CMP_LT_OQ));
}

// The number of holes of in[0, n).
STEREO_TARGET_AVX512 int CountHolesAvx512(const float* in, int n) {
  int count = 0;
  for (int p = 0; p < n; p += 16) {
    const __mmask16 lanes = simd::FirstLanes16(n - p);
    count += __builtin_popcount(HoleLanes(_mm512_maskz_loadu_ps(lanes, in + p), lanes));
  }
  return count;
}

// The holes of a width x height map in raster order (index, x, y; the arrays hold
// CountHolesAvx512's count), and start[p] = 0 for a valid pixel, -1 for a hole (unless null).
STEREO_TARGET_AVX512 void ListHolesAvx512(const float* in, int width, int height, int* holes, int* hole_x,
                                          int* hole_y, int16_t* start) {
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int count = 0;
  for (int y = 0; y < height; ++y) {
    const float* row = in + static_cast<size_t>(y) * width;
    const __m512i vy = _mm512_set1_epi32(y);
    for (int x = 0; x < width; x += 16) {
      const __mmask16 lanes = simd::FirstLanes16(width - x);
      const __mmask16 hole = HoleLanes(_mm512_maskz_loadu_ps(lanes, row + x), lanes);
      if (start != nullptr) {
        _mm256_mask_storeu_epi16(start + static_cast<size_t>(y) * width + x, lanes, _mm256_movm_epi16(hole));
      }
      if (hole == 0) continue;
      const __m512i vx = _mm512_add_epi32(_mm512_set1_epi32(x), lane);
      _mm512_mask_compressstoreu_epi32(holes + count, hole, _mm512_add_epi32(_mm512_set1_epi32(y * width), vx));
      _mm512_mask_compressstoreu_epi32(hole_x + count, hole, vx);
      _mm512_mask_compressstoreu_epi32(hole_y + count, hole, vy);
      count += __builtin_popcount(hole);
    }
  }
}

STEREO_IGNORE_GCC105593_END
#endif

}  // namespace

void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity) {
  InterpolateBuffers buffers;
  InterpolateOutliers(options, guide, outliers, disparity, &buffers);
}

void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity, InterpolateBuffers* buffers) {
  const std::string stage = "interpolate";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  const int width = disparity->cols, height = disparity->rows;
  internal::CheckOutliers(outliers, width, height, stage);
  if (options.only_classified && outliers.empty()) {
    throw InvalidArgument(stage + ": only_classified=true needs the outliers map; run lr_check first");
  }
  if (!outliers.empty()) internal::CheckGuide(guide, width, height, stage);

  // For each direction, nearest[p] = the number of steps from p to the first valid pixel met
  // walking from p (or -1), by dynamic programming: nearest[p] = 1 if p + dir is valid, else
  // nearest[p + dir] + 1 (-1 stays -1). That is O(16 N) whatever the hole sizes, and equal to
  // walking step by step; the found pixel is p + steps * dir, so no pixel index is divided back
  // into its coordinates (four integer divisions per hole and direction before). Only holes
  // (invalid pixels) need nearest[] and a fill, and the recursion only reads nearest[] of holes,
  // so each direction walks the list of holes: forwards or backwards so that p + dir comes
  // before p (rows for dy != 0; within the row for dy = 0).
  // Both the occlusion rule (min d) and the mismatch rule (min (colour, d)) take a candidate
  // only when it is strictly better, so the result is the first of the best candidates in
  // direction order. The directions therefore go in kGroups fixed groups (each a task with its
  // own nearest[] and winners, so the two threads share the work), and the groups' winners are
  // merged in group order by the same strict rule: the same first best candidate whatever the
  // thread count (one thread ran all 16 directions before: KITTI 4.1 ms wall).
  cv::Mat& input = buffers->input;  // sources are never pixels filled by this pass
  disparity->copyTo(input);
  const float* in = input.ptr<float>(0);
  const int n = width * height;
  std::vector<int>& holes = buffers->holes;
  std::vector<int>& hole_x = buffers->hole_x;
  std::vector<int>& hole_y = buffers->hole_y;
  const bool narrow = std::max(width, height) <= 32767;
  // The recursion's start values (0 valid, -1 hole), for the groups to copy: written by the
  // vector listing pass (int16 entries only; otherwise each group writes its own).
  std::vector<int16_t>& start = buffers->start;
  bool have_start = false;
#ifdef STEREO_SIMD_X86
  if (ActiveSimd() == SimdLevel::kAvx512) {
    // Vector passes (count, then list with compress stores): the push_back loop took ~0.5 ms
    // a KITTI frame on one thread while the other waited.
    const int total = CountHolesAvx512(in, n);
    holes.resize(total);
    hole_x.resize(total);
    hole_y.resize(total);
    start.resize(narrow ? n : 0);
    ListHolesAvx512(in, width, height, holes.data(), hole_x.data(), hole_y.data(), narrow ? start.data() : nullptr);
    have_start = narrow;
  } else
#endif
  {
    holes.clear();
    hole_x.clear();
    hole_y.clear();
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        if (DisparityMap::IsValid(in[y * width + x])) continue;
        holes.push_back(y * width + x);
        hole_x.push_back(x);
        hole_y.push_back(y);
      }
    }
  }
  const int count = static_cast<int>(holes.size());
  // Per hole: whether the mismatch rule picks its winner.
  std::vector<char>& mismatch = buffers->mismatch;
  mismatch.resize(holes.size());
  for (int i = 0; i < count; ++i) {
    mismatch[i] = !outliers.empty() && outliers.ptr<unsigned char>(hole_y[i])[hole_x[i]] == kMismatch;
  }
  // The winners are kept per hole (best[i] for holes[i]): only holes get one, so nothing of
  // image size is cleared per frame.
  for (InterpolateBuffers::Group& group : buffers->groups) {
    group.best.assign(holes.size(), DisparityMap::kInvalid);
    group.best_color.assign(holes.size(), 0.0f);
  }
  // Whether candidate (d, color) beats the winner (best, best_color) of a hole of class `cls`.
  auto better = [](bool mismatch, float d, float color, float best, float best_color) {
    if (!DisparityMap::IsValid(best)) return true;
    return mismatch ? color < best_color || (color == best_color && d < best) : d < best;
  };
  // nearest[] holds 0 for a valid pixel (a hole's entry is -1 or >= 1), so the recursion's
  // "is p + dir valid, else its steps" is one read of one array (these reads miss the caches;
  // two arrays were read before), and int16 entries (every ray is shorter than 32767 steps up
  // to that image size) halve its footprint; larger images take int32 entries.
  auto run = [&](auto& nearest, int first_direction, int end_direction, InterpolateBuffers::Group& group) {
    std::vector<float>& best = group.best;
    std::vector<float>& best_color = group.best_color;
    std::vector<int>& found = group.found;
    found.resize(holes.size());
    nearest.resize(n);
    if constexpr (std::is_same_v<std::remove_reference_t<decltype(nearest[0])>, int16_t>) {
      if (have_start) {
        std::copy(start.begin(), start.end(), nearest.begin());
      } else {
        for (int p = 0; p < n; ++p) nearest[p] = DisparityMap::IsValid(in[p]) ? 0 : -1;
      }
    } else {
      for (int p = 0; p < n; ++p) nearest[p] = DisparityMap::IsValid(in[p]) ? 0 : -1;
    }
    for (int direction = first_direction; direction < end_direction; ++direction) {
      const int dx = kDirections[direction][0], dy = kDirections[direction][1];
      const int offset = dy * width + dx;  // p + dir as a pixel index
      // p + dir must be visited before p: later rows first for dy > 0, later columns first for
      // dy = 0 and dx > 0 (the list is in raster order).
      const bool backwards = dy > 0 || (dy == 0 && dx > 0);
      // First the recursion alone (found[i]: hole i's steps to its source, -1 for none within
      // max_steps), then the candidates: their source pixels (of the input map and the guide)
      // miss the caches, and with the steps known they are prefetched a few holes ahead (inside
      // the recursion's loop each miss stalled it: ~60 % of this stage's samples).
      for (int step = 0; step < count; ++step) {
        const int i = backwards ? count - 1 - step : step;
        const int p = holes[i], x = hole_x[i], y = hole_y[i];
        const int xx = x + dx, yy = y + dy;
        int steps = -1;
        if (xx >= 0 && xx < width && yy >= 0 && yy < height) {
          const int there = nearest[p + offset];
          steps = there < 0 ? -1 : there + 1;
        }
        nearest[p] = static_cast<std::remove_reference_t<decltype(nearest[p])>>(steps);
        found[i] = steps > options.max_steps ? -1 : steps;
      }
      auto prefetch = [&](int i) {
        const int steps = found[i];
        if (steps < 0) return;
        internal::PrefetchLine(in + holes[i] + steps * offset);
        if (mismatch[i]) {
          internal::PrefetchLine(guide.ptr<float>(hole_y[i] + steps * dy) + (hole_x[i] + steps * dx) * guide.channels());
        }
      };
      for (int i = 0; i < std::min(count, kHolesAhead); ++i) prefetch(i);
      for (int i = 0; i < count; ++i) {
        if (i + kHolesAhead < count) prefetch(i + kHolesAhead);
        const int steps = found[i];
        if (steps < 0) continue;
        const int x = hole_x[i], y = hole_y[i];
        const float d = in[holes[i] + steps * offset];
        if (mismatch[i]) {
          const float color = internal::ColorL1(guide, y, x, y + steps * dy, x + steps * dx);
          if (better(true, d, color, best[i], best_color[i])) {
            best[i] = d;
            best_color[i] = color;
          }
        } else if (better(false, d, 0.0f, best[i], best_color[i])) {
          best[i] = d;
        }
      }
    }
  };
  constexpr int kGroups = InterpolateBuffers::kGroups;
  constexpr int kPerGroup = 16 / kGroups;
  static_assert(16 % kGroups == 0, "the groups share the 16 directions evenly");
  ParallelFor(0, kGroups, 1, [&](int g, int) {
    InterpolateBuffers::Group& group = buffers->groups[g];
    if (narrow) {
      run(group.nearest, g * kPerGroup, (g + 1) * kPerGroup, group);
    } else {
      run(group.nearest_wide, g * kPerGroup, (g + 1) * kPerGroup, group);
    }
  });
  std::vector<float>& best = buffers->groups[0].best;
  std::vector<float>& best_color = buffers->groups[0].best_color;
  for (int g = 1; g < kGroups; ++g) {
    const std::vector<float>& other = buffers->groups[g].best;
    const std::vector<float>& other_color = buffers->groups[g].best_color;
    for (int i = 0; i < count; ++i) {
      if (!DisparityMap::IsValid(other[i])) continue;
      if (better(mismatch[i], other[i], other_color[i], best[i], best_color[i])) {
        best[i] = other[i];
        best_color[i] = other_color[i];
      }
    }
  }
  for (int i = 0; i < count; ++i) {
    const int x = hole_x[i], y = hole_y[i];
    const int cls = outliers.empty() ? static_cast<int>(kOcclusion) : outliers.ptr<unsigned char>(y)[x];
    if (options.only_classified && cls != kOcclusion && cls != kMismatch) continue;
    disparity->ptr<float>(y)[x] = best[i];
  }
}

void InterpolateStage::Run(const Context&, StereoFrame* frame) const {
  internal::CheckDisparityMat(frame->disparity.values, "interpolate", "disparity");
  internal::CheckSize(frame->disparity.values, frame->left.width(), frame->left.height(),
                      "interpolate", "disparity");
  std::lock_guard<std::mutex> lock(mutex_);
  InterpolateOutliers(options_, frame->left.pixels, frame->outliers, &frame->disparity.values,
                      &buffers_);
}

}  // namespace stereo::refine
