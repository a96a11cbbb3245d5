// Scanline optimisation: horizontal directions per row (parallel over rows), vertical ones per
// block of columns (parallel over blocks), each direction's path costs kept for one pixel (rows)
// or one row of the block (columns). Additions into the output happen in a fixed order
// (left->right + right->left, + top->bottom, + bottom->top, * 1/4) for any thread count.
#include "stereo/aggregation/scanline.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <vector>

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool ScanlineOptions::IsValid(std::string* error) const {
  if (!(pi1 >= 0.0f) || !std::isfinite(pi1)) {
    *error = "pi1 must be a finite number >= 0, got " + std::to_string(pi1);
    return false;
  }
  if (!(pi2 >= pi1) || !std::isfinite(pi2)) {
    *error = "pi2 must be >= pi1 (" + std::to_string(pi1) + "), got " + std::to_string(pi2);
    return false;
  }
  if (!(tau > 0.0f)) {
    *error = "tau must be > 0, got " + std::to_string(tau);
    return false;
  }
  return true;
}

namespace {

constexpr int kRowGrain = 4;
constexpr int kColumnBlock = 16;

// Max channel difference between (y0, x0) and (y1, x1).
float ColourDiff(const cv::Mat& m, int y0, int x0, int y1, int x1) {
  const int c = m.channels();
  const float* a = m.ptr<float>(y0) + x0 * c;
  const float* b = m.ptr<float>(y1) + x1 * c;
  float d = std::fabs(a[0] - b[0]);
  for (int i = 1; i < c; ++i) d = std::max(d, std::fabs(a[i] - b[i]));
  return d;
}

// Max channel difference of every pixel to its left neighbour (dx) and upper neighbour (dy);
// 0 in the first column / row. A step along r = (0, ±1) or (±1, 0) between p and p - r looks up
// the pixel of the pair that lies to the right / below.
struct NeighbourDiffs {
  cv::Mat dx, dy;  // CV_32FC1
  explicit NeighbourDiffs(const cv::Mat& m)
      : dx(m.rows, m.cols, CV_32FC1, cv::Scalar(0)), dy(m.rows, m.cols, CV_32FC1, cv::Scalar(0)) {
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        if (x > 0) dx.at<float>(y, x) = ColourDiff(m, y, x, y, x - 1);
        if (y > 0) dy.at<float>(y, x) = ColourDiff(m, y, x, y - 1, x);
      }
  }
  // Dc between (y, x) and (qy, qx), 4-neighbours.
  float Between(int y, int x, int qy, int qx) const {
    if (qy == y) return dx.at<float>(y, std::max(x, qx));
    return dy.at<float>(std::max(y, qy), x);
  }
};

struct Context2 {
  const float* cost = nullptr;  // W x H x D floats, non-computable cells already replaced
  const NeighbourDiffs* left = nullptr;
  const NeighbourDiffs* right = nullptr;
  int w = 0, h = 0, nd = 0, dmin = 0;
  ScanlineOptions o;
};

// One step of the recursion at p = (y, x) coming from q = p - r = (qy, qx); writes l (D values).
void Step(const Context2& c, int y, int x, int qy, int qx, const float* lq, float* l) {
  const float* cp = c.cost + (static_cast<size_t>(y) * c.w + x) * c.nd;
  float minq = lq[0];
  for (int k = 1; k < c.nd; ++k) minq = std::min(minq, lq[k]);
  const bool d1 = c.left->Between(y, x, qy, qx) >= c.o.tau;
  for (int k = 0; k < c.nd; ++k) {
    const int xr = x - c.dmin - k, xqr = qx - c.dmin - k;
    bool d2 = false;
    if (xr >= 0 && xr < c.w && xqr >= 0 && xqr < c.w) d2 = c.right->Between(y, xr, qy, xqr) >= c.o.tau;
    const float div = d1 && d2 ? 10.0f : (d1 || d2 ? 4.0f : 1.0f);
    const float p1 = c.o.pi1 / div, p2 = c.o.pi2 / div;
    float m = lq[k];
    if (k > 0) m = std::min(m, lq[k - 1] + p1);
    if (k + 1 < c.nd) m = std::min(m, lq[k + 1] + p1);
    m = std::min(m, minq + p2);
    l[k] = cp[k] + m - minq;
  }
}

}  // namespace

void AggregateScanline(const Context& context, const CostVolume& in, const Image& left,
                       const Image& right, const ScanlineOptions& options, CostVolume* out) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("scanline: " + error);
  if (in.empty()) throw InvalidArgument("scanline: the input cost volume is empty");
  if (in.polarity() != Polarity::kCost) {
    throw InvalidArgument("scanline: needs a cost volume (lower is better), got a similarity volume");
  }
  if (out == &in) throw InvalidArgument("scanline: the output volume must not be the input volume");
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  if (left.width() != w || left.height() != h || right.width() != w || right.height() != h ||
      left.channels() != right.channels()) {
    throw InvalidArgument("scanline: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h) + " and the same channel count");
  }
  const size_t cells = in.num_elements();
  CheckMemoryBudget(context, cells * sizeof(float) * 2,
                    "scanline float volumes " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd));
  // Float costs with non-computable cells replaced by the largest computable cost.
  std::vector<float> cost(cells);
  float cmax = 0.0f;
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    for (size_t i = 0; i < cells; ++i) {
      if (internal::Computable(src[i], worst)) cmax = std::max(cmax, static_cast<float>(src[i]));
    }
    for (size_t i = 0; i < cells; ++i) {
      cost[i] = internal::Computable(src[i], worst) ? static_cast<float>(src[i]) : cmax;
    }
  });
  Context2 c;
  c.cost = cost.data();
  const NeighbourDiffs left_diffs(left.pixels), right_diffs(right.pixels);
  c.left = &left_diffs;
  c.right = &right_diffs;
  c.w = w;
  c.h = h;
  c.nd = nd;
  c.dmin = in.min_disparity();
  c.o = options;
  out->Reset(w, h, in.min_disparity(), nd, CostType::kF32, Polarity::kCost);
  float* o = out->data<float>();
  auto at = [&](int y, int x) { return (static_cast<size_t>(y) * w + x) * nd; };

  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    std::vector<float> a(nd), b(nd);
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < w; ++x) {  // left -> right
        if (x == 0) {
          std::copy(c.cost + at(y, 0), c.cost + at(y, 0) + nd, a.begin());
        } else {
          Step(c, y, x, y, x - 1, a.data(), b.data());
          a.swap(b);
        }
        std::copy(a.begin(), a.end(), o + at(y, x));
      }
      for (int x = w - 1; x >= 0; --x) {  // right -> left
        if (x == w - 1) {
          std::copy(c.cost + at(y, x), c.cost + at(y, x) + nd, a.begin());
        } else {
          Step(c, y, x, y, x + 1, a.data(), b.data());
          a.swap(b);
        }
        for (int k = 0; k < nd; ++k) o[at(y, x) + k] += a[k];
      }
    }
  });
  const int num_blocks = (w + kColumnBlock - 1) / kColumnBlock;
  ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
    std::vector<float> a(static_cast<size_t>(kColumnBlock) * nd), b(a.size());
    for (int block = b0; block < b1; ++block) {
      const int x0 = block * kColumnBlock, x1 = std::min(w, x0 + kColumnBlock);
      for (int pass = 0; pass < 2; ++pass) {  // top -> bottom, then bottom -> top
        for (int i = 0; i < h; ++i) {
          const int y = pass == 0 ? i : h - 1 - i, qy = pass == 0 ? y - 1 : y + 1;
          for (int x = x0; x < x1; ++x) {
            float* la = a.data() + static_cast<size_t>(x - x0) * nd;
            float* lb = b.data() + static_cast<size_t>(x - x0) * nd;
            if (i == 0) {
              std::copy(c.cost + at(y, x), c.cost + at(y, x) + nd, la);
            } else {
              Step(c, y, x, qy, x, la, lb);
              std::copy(lb, lb + nd, la);
            }
            float* dst = o + at(y, x);
            if (pass == 0) {
              for (int k = 0; k < nd; ++k) dst[k] += la[k];
            } else {
              for (int k = 0; k < nd; ++k) dst[k] = (dst[k] + la[k]) * 0.25f;
            }
          }
        }
      }
    }
  });
}

void ScanlineStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AggregateScanline(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
