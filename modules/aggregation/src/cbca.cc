// Cross-based aggregation, one disparity slice at a time. Every disparity is independent (its
// support regions depend on d only through the right image's arms), so all passes of a slice run
// on H x W scratch that stays in cache instead of on whole-volume temporaries:
//   the volume is read in blocks of kDisparityBlock disparities into a D-major copy (one strided
//   read per block, not per disparity), each slice is aggregated and written back into the block,
//   and the block is scattered into the output.
// One pass = two stages on a slice:
//   stage 1 sums every cell's own segment (horizontal or vertical) into float sums plus uint16
//           summed weights;
//   stage 2 sums those over the other direction's segment of the pixel and normalises.
// Vertical segments are rows of the transposed slice: stage 1 writes its output transposed, so
// every stage runs along contiguous rows with one row of prefix sums in L1 (column prefix sums
// over the whole slice would miss the cache at every segment end).
// Segment sums are differences of prefix sums accumulated in double in a fixed order (x along
// rows, y down columns), so results do not depend on the thread count.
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

// 16 floats = one cache line of a pixel's disparity vector.
constexpr int kDisparityBlock = 16;

// Arms of one image in both layouts: row-major (left, right: y-major) for horizontal segments and
// transposed (up, down: x-major) for vertical ones, so that both kinds of segment are rows.
struct ArmRows {
  std::vector<int16_t> left, right;  // H x W
  std::vector<int16_t> up, down;     // W x H (transposed)
  ArmRows() = default;
  ArmRows(const CrossArms& arms, int w, int h)
      : left(static_cast<size_t>(w) * h), right(left.size()), up(left.size()), down(left.size()) {
    for (int y = 0; y < h; ++y) {
      const int16_t* l = arms.left.ptr<int16_t>(y);
      const int16_t* r = arms.right.ptr<int16_t>(y);
      const int16_t* u = arms.up.ptr<int16_t>(y);
      const int16_t* d = arms.down.ptr<int16_t>(y);
      std::copy(l, l + w, left.begin() + static_cast<size_t>(y) * w);
      std::copy(r, r + w, right.begin() + static_cast<size_t>(y) * w);
      for (int x = 0; x < w; ++x) {
        up[static_cast<size_t>(x) * h + y] = u[x];
        down[static_cast<size_t>(x) * h + y] = d[x];
      }
    }
  }
};

// Per-worker scratch for one slice. A slice is held row-major (R, H x W) or transposed
// (T, W x H); every stage reads rows of one layout and, in stage 1, writes the other.
struct SliceScratch {
  std::vector<float> value;        // current values (FLT_MAX where weight is 0)
  std::vector<uint8_t> weight;     // 0/1 weights of `value`
  std::vector<float> sum;          // stage-1 sums
  std::vector<uint16_t> count;     // stage-1 summed weights
  std::vector<int16_t> left, right;  // horizontal arms of this disparity, R layout
  std::vector<int16_t> up, down;     // vertical arms of this disparity, T layout
  std::vector<double> prefix;      // one row's prefix sums (max(W, H) + 1)
  std::vector<int32_t> prefix_w;

  SliceScratch(int w, int h)
      : value(static_cast<size_t>(w) * h), weight(value.size()), sum(value.size()),
        count(value.size()), left(value.size()), right(value.size()), up(value.size()),
        down(value.size()), prefix(std::max(w, h) + 1), prefix_w(prefix.size()) {}
};

// Arms of disparity d: the left image's arm at (x, y), intersected with the right image's arm
// at (x - d, y) when enabled and inside the image.
void SliceArms(const ArmRows& la, const ArmRows& ra, bool use_right, int w, int h, int d,
               SliceScratch* s) {
  s->left = la.left;
  s->right = la.right;
  s->up = la.up;
  s->down = la.down;
  if (!use_right) return;
  // Columns x with 0 <= x - d < w take the intersection.
  const int xb = std::clamp(d, 0, w), xe = std::clamp(w + d, 0, w);
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    int16_t* l = s->left.data() + row;
    int16_t* r = s->right.data() + row;
    const int16_t* rl = ra.left.data() + row - d;
    const int16_t* rr = ra.right.data() + row - d;
    for (int x = xb; x < xe; ++x) {
      l[x] = std::min(l[x], rl[x]);
      r[x] = std::min(r[x], rr[x]);
    }
  }
  for (int x = xb; x < xe; ++x) {  // T layout: row x of the left, row x - d of the right
    int16_t* u = s->up.data() + static_cast<size_t>(x) * h;
    int16_t* dn = s->down.data() + static_cast<size_t>(x) * h;
    const int16_t* ru = ra.up.data() + static_cast<size_t>(x - d) * h;
    const int16_t* rd = ra.down.data() + static_cast<size_t>(x - d) * h;
    for (int y = 0; y < h; ++y) {
      u[y] = std::min(u[y], ru[y]);
      dn[y] = std::min(dn[y], rd[y]);
    }
  }
}

// Segment sums along the rows of a rows x len layout: element i of row r sums src over
// [i - lo, i + hi] of its row (the arms of that element). Stage 1 (Normalise = false) writes
// sums and counts into the other layout (out index i * rows + r); stage 2 writes means (FLT_MAX
// for empty) and 0/1 weights in the same layout. Prefix sums run in double in index order, so
// results do not depend on the layout or the thread count.
template <bool Normalise, typename W>
void RowStage(int rows, int len, const float* __restrict src, const W* __restrict src_w,
              const int16_t* __restrict lo, const int16_t* __restrict hi, SliceScratch* s) {
  double* __restrict prefix = s->prefix.data();
  int32_t* __restrict prefix_w = s->prefix_w.data();
  float* __restrict sum_out = s->sum.data();
  uint16_t* __restrict count_out = s->count.data();
  float* __restrict mean_out = s->value.data();
  uint8_t* __restrict weight_out = s->weight.data();
  for (int r = 0; r < rows; ++r) {
    const size_t row = static_cast<size_t>(r) * len;
    // Running sums in registers: reloading prefix[i] would put a store-to-load round trip on
    // the dependency chain of every element.
    double run = 0.0;
    int32_t run_w = 0;
    prefix[0] = 0.0;
    prefix_w[0] = 0;
    for (int i = 0; i < len; ++i) {
      const int wt = src_w[row + i];
      run += wt ? static_cast<double>(src[row + i]) : 0.0;
      run_w += wt;
      prefix[i + 1] = run;
      prefix_w[i + 1] = run_w;
    }
    for (int i = 0; i < len; ++i) {
      const int a = i - lo[row + i], b = i + hi[row + i] + 1;
      const double sum = prefix[b] - prefix[a];
      const int32_t c = prefix_w[b] - prefix_w[a];
      if (Normalise) {
        mean_out[row + i] = c > 0 ? static_cast<float>(sum / c) : FLT_MAX;
        weight_out[row + i] = c > 0;
      } else {
        const size_t o = static_cast<size_t>(i) * rows + r;
        sum_out[o] = static_cast<float>(sum);
        count_out[o] = static_cast<uint16_t>(c);
      }
    }
  }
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
  const size_t pixels = static_cast<size_t>(w) * h;
  const int num_blocks = (nd + kDisparityBlock - 1) / kDisparityBlock;
  // Per worker: the block copy, the slice scratch (values, weights, sums, counts, 4 arms) and
  // the column prefix sums.
  const size_t per_worker = pixels * (kDisparityBlock * sizeof(float) + 4 + 1 + 4 + 2 + 4 * 2) +
                            static_cast<size_t>(w) * (h + 1) * (sizeof(double) + sizeof(int32_t));
  const size_t workers = static_cast<size_t>(std::min(NumThreads(), num_blocks));
  CheckMemoryBudget(context, pixels * nd * sizeof(float) + workers * per_worker,
                    "cbca output " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " float32 plus per-thread slice scratch");
  const ArmRows left_arms(ComputeCrossArms(left, options.arms()), w, h);
  ArmRows right_arms;
  if (options.use_right) right_arms = ArmRows(ComputeCrossArms(right, options.arms()), w, h);
  const int dmin = in.min_disparity();
  const bool similarity = in.polarity() == Polarity::kSimilarity;

  out->Reset(w, h, dmin, nd, CostType::kF32, in.polarity());
  float* dst = out->data<float>();
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
      SliceScratch s(w, h);
      std::vector<float> block(pixels * kDisparityBlock);
      std::vector<uint8_t> block_w(block.size());
      for (int blk = b0; blk < b1; ++blk) {
        const int k0 = blk * kDisparityBlock, nk = std::min(nd, k0 + kDisparityBlock) - k0;
        // Gather: block[j][p] = volume(p, k0 + j); non-computable cells weigh 0.
        for (size_t p = 0; p < pixels; ++p) {
          const T* cell = src + p * nd + k0;
          for (int j = 0; j < nk; ++j) {
            const bool ok = internal::Computable(cell[j], worst);
            block[j * pixels + p] = ok ? static_cast<float>(cell[j]) : FLT_MAX;
            block_w[j * pixels + p] = ok;
          }
        }
        for (int j = 0; j < nk; ++j) {
          SliceArms(left_arms, right_arms, options.use_right, w, h, dmin + k0 + j, &s);
          std::copy(block.begin() + j * pixels, block.begin() + (j + 1) * pixels, s.value.begin());
          std::copy(block_w.begin() + j * pixels, block_w.begin() + (j + 1) * pixels, s.weight.begin());
          // Iterations alternate layouts: horizontal-first passes start in R and end in T,
          // vertical-first ones the reverse.
          for (int it = 0; it < options.iterations; ++it) {
            // Stage 1 adds values of weight 0/1; stage 2 adds stage-1 sums and their counts, so
            // the quotient is the mean over all computable cells of the cross-shaped support.
            if (it % 2 == 0) {
              RowStage<false>(h, w, s.value.data(), s.weight.data(), s.left.data(), s.right.data(), &s);
              RowStage<true>(w, h, s.sum.data(), s.count.data(), s.up.data(), s.down.data(), &s);
            } else {
              RowStage<false>(w, h, s.value.data(), s.weight.data(), s.up.data(), s.down.data(), &s);
              RowStage<true>(h, w, s.sum.data(), s.count.data(), s.left.data(), s.right.data(), &s);
            }
          }
          const bool transposed = options.iterations % 2 == 1;
          float* slice = block.data() + j * pixels;
          for (int y = 0; y < h; ++y) {
            for (int x = 0; x < w; ++x) {
              const size_t p = static_cast<size_t>(y) * w + x;
              const size_t q = transposed ? static_cast<size_t>(x) * h + y : p;
              // FLT_MAX marks empty supports; the float similarity worst value is lowest().
              slice[p] = similarity && !s.weight[q] ? -FLT_MAX : s.value[q];
            }
          }
        }
        for (size_t p = 0; p < pixels; ++p) {
          float* cell = dst + p * nd + k0;
          for (int j = 0; j < nk; ++j) cell[j] = block[j * pixels + p];
        }
      }
    });
  });
}

void CbcaStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AggregateCbca(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
