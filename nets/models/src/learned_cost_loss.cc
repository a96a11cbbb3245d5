#include "stereo/nn/models/learned_cost_loss.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {
namespace {

// SplitMix64 finaliser: the random negative's draw from the example's coordinates.
uint64_t Mix(uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

constexpr int kMinNegativeGap = 2;   // |k - g| of a negative, disparities
constexpr double kRandomSpan = 6.0;  // random negatives at gap 2 .. 2 + span

}  // namespace

PatchHingeLoss ComputePatchHingeLoss(const Tensor& similarity, const Tensor& gt, double margin) {
  if (similarity.dim() != 4 || gt.dim() != 3 || gt.size(0) != similarity.size(0) ||
      gt.size(1) != similarity.size(2) || gt.size(2) != similarity.size(3) || gt.dtype() != DType::kF32) {
    throw InvalidArgument("patch hinge loss: expected a N x D x H x W similarity volume and N x H x W float GT, got " +
                          ShapeString(similarity.shape()) + " and " + ShapeString(gt.shape()));
  }
  const int64_t n = similarity.size(0), d = similarity.size(1), h = similarity.size(2), w = similarity.size(3);
  const int64_t plane = h * w;
  const Tensor sim = similarity.Detach().To(DType::kF32);
  const float* s = sim.data<float>();
  const float* g = gt.data<float>();
  std::vector<int64_t> index(static_cast<size_t>(n * 4 * plane), 0);
  std::vector<float> weight(static_cast<size_t>(n * 2 * plane), 0.0f), mask(static_cast<size_t>(n * plane), 0.0f);
  int64_t examples = 0;
  for (int64_t b = 0; b < n; ++b)
    for (int64_t y = 0; y < h; ++y)
      for (int64_t x = 0; x < w; ++x) {
        const int64_t p = y * w + x;
        const float gv = g[b * plane + p];
        if (!(gv > 0.0f) || !(gv < static_cast<float>(d - 1))) continue;
        const int64_t f = static_cast<int64_t>(std::floor(gv));
        if (x - f - 1 < 0) continue;
        const int64_t last = std::min<int64_t>(d - 1, x);
        const float* col = s + b * d * plane + p;
        int64_t hard = -1;
        for (int64_t k = 0; k <= last; ++k) {
          if (std::fabs(static_cast<double>(k) - gv) < kMinNegativeGap) continue;
          if (hard < 0 || col[k * plane] > col[hard * plane]) hard = k;
        }
        if (hard < 0) continue;
        uint32_t bits;
        std::memcpy(&bits, &gv, sizeof(bits));
        const uint64_t r = Mix((static_cast<uint64_t>(b) << 48) ^ (static_cast<uint64_t>(y) << 32) ^
                               (static_cast<uint64_t>(x) << 16) ^ Mix(bits));
        const double u = kMinNegativeGap + kRandomSpan * static_cast<double>(r >> 11) * 0x1.0p-53;
        int64_t random = static_cast<int64_t>(std::lround((r & 1) ? gv + u : gv - u));
        if (random < 0 || random > last) random = static_cast<int64_t>(std::lround((r & 1) ? gv - u : gv + u));
        if (random < 0 || random > last) random = hard;
        const float a = gv - static_cast<float>(f);
        const int64_t base = b * 4 * plane + p;
        index[base] = f;
        index[base + plane] = f + 1;
        index[base + 2 * plane] = hard;
        index[base + 3 * plane] = random;
        weight[b * 2 * plane + p] = 1.0f - a;
        weight[b * 2 * plane + plane + p] = a;
        mask[b * plane + p] = 1.0f;
        ++examples;
      }
  PatchHingeLoss out;
  out.examples = examples;
  if (examples == 0) {
    out.total = MulScalar(Sum(similarity), 0.0);  // zero, with a (zero) gradient path
    return out;
  }
  const Tensor picked = Gather(similarity, 1, Tensor::FromVector(index, {n, 4, h, w}));
  const DType type = similarity.dtype();
  const Tensor positive = Sum(Mul(picked.Narrow(1, 0, 2), Tensor::FromVector(weight, {n, 2, h, w}).To(type)), 1);
  const Tensor m = Tensor::FromVector(mask, {n, h, w}).To(type);
  const Tensor hinge_hard = Mul(Relu(AddScalar(Sub(Squeeze(picked.Narrow(1, 2, 1), 1), positive), margin)), m);
  const Tensor hinge_random = Mul(Relu(AddScalar(Sub(Squeeze(picked.Narrow(1, 3, 1), 1), positive), margin)), m);
  const double scale = 1.0 / static_cast<double>(examples);
  out.hard = Sum(hinge_hard).item() * scale;
  out.random = Sum(hinge_random).item() * scale;
  out.total = MulScalar(Add(Sum(hinge_hard), Sum(hinge_random)), 0.5 * scale);
  return out;
}

Tensor SimilarityWta(const Tensor& similarity) {
  if (similarity.dim() != 4) throw InvalidArgument("SimilarityWta: expected N x D x H x W, got " + ShapeString(similarity.shape()));
  const int64_t n = similarity.size(0), d = similarity.size(1), h = similarity.size(2), w = similarity.size(3);
  const int64_t plane = h * w;
  const Tensor sim = similarity.Detach().To(DType::kF32);
  const float* s = sim.data<float>();
  std::vector<float> out(static_cast<size_t>(n * plane));
  for (int64_t b = 0; b < n; ++b)
    for (int64_t p = 0; p < plane; ++p) {
      const int64_t last = std::min<int64_t>(d - 1, p % w);
      const float* col = s + b * d * plane + p;
      int64_t best = 0;
      for (int64_t k = 1; k <= last; ++k) if (col[k * plane] > col[best * plane]) best = k;
      out[static_cast<size_t>(b * plane + p)] = static_cast<float>(best);
    }
  return Tensor::FromVector(out, {n, h, w});
}

}  // namespace stereo::nn::models
