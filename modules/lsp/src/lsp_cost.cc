// LSP cost, part 2: the cost volume between descriptors (l1, l2, hamming) and the stages lsp,
// lsp_ad and lsp_census.
//
// For a fixed left pixel x the right descriptors at x - d of consecutive disparities are
// consecutive in a reversed copy of the right row (rrev[W-1-xr] = R[xr]), so the float metrics
// accumulate entry by entry into the pixel's D costs with contiguous loads and stores (the
// compiler vectorises the inner loop along D; -ffp-contract=off keeps every element's sum in the
// naive order, so the results are exact against the reference). The hamming metric packs the
// sign bits into Census descriptors and reuses the SIMD-popcount Hamming volume of
// stereo::census, so it runs exactly as fast per pixel-disparity as the census cost.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "stereo/census/census_costs.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/progress.h"
#include "stereo/lsp/lsp_cost.h"
#include "lsp_internal.h"

namespace stereo::lsp {
namespace {

using internal::kRowGrain;

void CheckPair(const Image& left, const Image& right, int num_disparities, const std::string& stage) {
  if (left.empty() || right.empty()) throw InvalidArgument(stage + ": left or right image is empty");
  if (left.width() != right.width() || left.height() != right.height() ||
      left.channels() != right.channels()) {
    throw InvalidArgument(stage + ": left image is " + std::to_string(left.width()) + "x" +
                          std::to_string(left.height()) + "x" + std::to_string(left.channels()) +
                          " but right image is " + std::to_string(right.width()) + "x" +
                          std::to_string(right.height()) + "x" + std::to_string(right.channels()) +
                          "; expected the same size and channels");
  }
  if (num_disparities <= 0) {
    throw InvalidArgument(stage + ": disparity range must hold at least one level, got " +
                          std::to_string(num_disparities));
  }
}

inline void ValidIndexRange(int x, int width, int min_disparity, int num_disparities, int* kb, int* ke) {
  *kb = std::clamp(x - min_disparity - width + 1, 0, num_disparities);
  *ke = std::clamp(x - min_disparity + 1, 0, num_disparities);
  if (*ke < *kb) *ke = *kb;
}

// One row of a float volume from the row's descriptors: entry m of left pixel x is
// left[m][x], of right pixel x right[m][x] (M = left.size() pointers each).
template <bool kSquared>
void FloatRow(const std::vector<const float*>& left, const std::vector<const float*>& right, int width,
              int min_disparity, int num_disparities, std::vector<float>* rrev, float* out_row) {
  const int m_total = static_cast<int>(left.size());
  rrev->resize(static_cast<size_t>(m_total) * width);
  for (int m = 0; m < m_total; ++m) {
    const float* src = right[m];
    float* dst = rrev->data() + static_cast<size_t>(m) * width;
    for (int j = 0; j < width; ++j) dst[j] = src[width - 1 - j];
  }
  const float scale = kSquared ? 0.25f : 0.5f;
  for (int x = 0; x < width; ++x) {
    float* __restrict out = out_row + static_cast<size_t>(x) * num_disparities;
    int kb, ke;
    ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
    std::fill(out, out + kb, FLT_MAX);
    std::fill(out + ke, out + num_disparities, FLT_MAX);
    std::fill(out + kb, out + ke, 0.0f);
    const int base = width - 1 - x + min_disparity;
    for (int m = 0; m < m_total; ++m) {
      const float a = left[m][x];
      const float* __restrict r = rrev->data() + static_cast<size_t>(m) * width + base;
      for (int k = kb; k < ke; ++k) {
        const float d = a - r[k];
        out[k] += kSquared ? d * d : std::fabs(d);
      }
    }
    for (int k = kb; k < ke; ++k) out[k] *= scale;
  }
}

void FloatRowAny(bool squared, const std::vector<const float*>& left, const std::vector<const float*>& right,
                 int width, int min_disparity, int num_disparities, std::vector<float>* rrev, float* out_row) {
  if (squared) {
    FloatRow<true>(left, right, width, min_disparity, num_disparities, rrev, out_row);
  } else {
    FloatRow<false>(left, right, width, min_disparity, num_disparities, rrev, out_row);
  }
}

void PrepareFloatVolume(const Context& context, int width, int height, int min_disparity, int num_disparities,
                        int m_total, CostVolume* cost) {
  const size_t bytes = static_cast<size_t>(width) * height * num_disparities * sizeof(float);
  CheckMemoryBudget(context, bytes,
                    "lsp cost volume " + std::to_string(width) + "x" + std::to_string(height) + "x" +
                        std::to_string(num_disparities) + " float32");
  cost->Reset(width, height, min_disparity, num_disparities, CostType::kF32, Polarity::kCost);
  cost->set_cost_bound(m_total);
}

// Sign bits (entry m -> bit m % 64 of word m / 64) of one row's descriptors.
void PackRow(const std::vector<const float*>& entries, int width, float tau, int y,
             census::CensusDescriptors* out) {
  for (int w = 0; w < out->num_words; ++w) std::fill(out->row(w, y), out->row(w, y) + width, 0);
  for (size_t m = 0; m < entries.size(); ++m) {
    const float* s = entries[m];
    uint64_t* row = out->row(static_cast<int>(m / 64), y);
    const uint64_t bit = uint64_t{1} << (m % 64);
    for (int x = 0; x < width; ++x) {
      if (s[x] > tau) row[x] |= bit;
    }
  }
}

void InitBits(int width, int height, int m_total, census::CensusDescriptors* out) {
  out->width = width;
  out->height = height;
  out->num_bits = m_total;
  out->num_words = (m_total + 63) / 64;
  out->bits.assign(static_cast<size_t>(out->num_words) * width * height, 0);
}

std::vector<const float*> PlaneRows(const LspDescriptors& d, int y) {
  std::vector<const float*> rows;
  for (const cv::Mat& p : d.planes) rows.push_back(p.ptr<float>(y));
  return rows;
}

std::vector<const float*> BufferRows(const std::vector<float>& buffer, int m_total, int width) {
  std::vector<const float*> rows;
  for (int m = 0; m < m_total; ++m) rows.push_back(buffer.data() + static_cast<size_t>(m) * width);
  return rows;
}

void CheckDescriptors(const LspDescriptors& left, const LspDescriptors& right, int num_disparities) {
  bool ok = left.width > 0 && left.height > 0 && left.width == right.width && left.height == right.height &&
            !left.planes.empty() && left.planes.size() == right.planes.size();
  for (size_t m = 0; ok && m < left.planes.size(); ++m) {
    for (const cv::Mat* p : {&left.planes[m], &right.planes[m]}) {
      ok = ok && p->type() == CV_32FC1 && p->cols == left.width && p->rows == left.height;
    }
  }
  if (!ok) {
    throw InvalidArgument("lsp cost: left descriptors " + std::to_string(left.width) + "x" +
                          std::to_string(left.height) + "x" + std::to_string(left.planes.size()) +
                          " and right " + std::to_string(right.width) + "x" + std::to_string(right.height) +
                          "x" + std::to_string(right.planes.size()) +
                          "; expected equal, non-empty CV_32FC1 planes");
  }
  if (num_disparities <= 0) {
    throw InvalidArgument("lsp cost: disparity range must hold at least one level, got " +
                          std::to_string(num_disparities));
  }
}

}  // namespace

void LspCostVolume(const Context& context, const LspDescriptors& left, const LspDescriptors& right,
                   int min_disparity, int num_disparities, const LspCostOptions& options,
                   CostVolume* cost) {
  CheckDescriptors(left, right, num_disparities);
  const int width = left.width, height = left.height;
  const int m_total = static_cast<int>(left.planes.size());
  if (options.metric == LspMetric::kHamming) {
    if (m_total > 128) {
      throw InvalidArgument("lsp cost: metric=hamming needs at most 128 descriptor entries, got " +
                            std::to_string(m_total));
    }
    census::CensusDescriptors lb, rb;
    InitBits(width, height, m_total, &lb);
    InitBits(width, height, m_total, &rb);
    ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        PackRow(PlaneRows(left, y), width, options.tau, y, &lb);
        PackRow(PlaneRows(right, y), width, options.tau, y, &rb);
      }
    });
    census::HammingCostVolume(context, lb, rb, min_disparity, num_disparities, cost);
    return;
  }
  PrepareFloatVolume(context, width, height, min_disparity, num_disparities, m_total, cost);
  ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
    std::vector<float> rrev;
    for (int y = y0; y < y1; ++y) {
      FloatRowAny(options.metric == LspMetric::kL2, PlaneRows(left, y), PlaneRows(right, y), width,
                  min_disparity, num_disparities, &rrev,
                  cost->data<float>() + static_cast<size_t>(y) * width * num_disparities);
    }
  });
}

// Fused: descriptors are made row by row in per-chunk buffers and consumed at once (the volume
// row y needs only row y of both descriptor images), so no M-plane descriptor images are
// allocated. Same operations per element as ComputeLspDescriptors + LspCostVolume.
void ComputeLspCost(const Context& context, const Image& left, const Image& right, int min_disparity,
                    int num_disparities, const LspCostOptions& options, CostVolume* cost) {
  CheckPair(left, right, num_disparities, "lsp");
  ThrowIfInvalid(options, "lsp");
  const std::vector<cv::Mat> lf = FeatureMaps(left, options.features, options.mean_r);
  const std::vector<cv::Mat> rf = FeatureMaps(right, options.features, options.mean_r);
  const cv::Mat ln = internal::FeatureNorms(lf), rn = internal::FeatureNorms(rf);
  const std::vector<int> dilations = options.DilationList();
  const int width = left.width(), height = left.height(), m_total = options.descriptor_length();
  const float eps2 = options.eps * options.eps;
  if (options.metric == LspMetric::kHamming) {
    census::CensusDescriptors lb, rb;
    InitBits(width, height, m_total, &lb);
    InitBits(width, height, m_total, &rb);
    ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
      std::vector<float> buffer(static_cast<size_t>(m_total) * width);
      const std::vector<const float*> rows = BufferRows(buffer, m_total, width);
      for (int y = y0; y < y1; ++y) {
        internal::DescriptorRow(lf, ln, dilations, options.kernel, eps2, y, buffer.data());
        PackRow(rows, width, options.tau, y, &lb);
        internal::DescriptorRow(rf, rn, dilations, options.kernel, eps2, y, buffer.data());
        PackRow(rows, width, options.tau, y, &rb);
      }
    });
    census::HammingCostVolume(context, lb, rb, min_disparity, num_disparities, cost);
    return;
  }
  PrepareFloatVolume(context, width, height, min_disparity, num_disparities, m_total, cost);
  ProgressCounter progress(context, height);  // volume rows; lsp_ad / lsp_census add a short pass
  ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
    std::vector<float> lbuf(static_cast<size_t>(m_total) * width), rbuf(lbuf.size()), rrev;
    const std::vector<const float*> lrows = BufferRows(lbuf, m_total, width), rrows = BufferRows(rbuf, m_total, width);
    for (int y = y0; y < y1; ++y) {
      internal::DescriptorRow(lf, ln, dilations, options.kernel, eps2, y, lbuf.data());
      internal::DescriptorRow(rf, rn, dilations, options.kernel, eps2, y, rbuf.data());
      FloatRowAny(options.metric == LspMetric::kL2, lrows, rrows, width, min_disparity, num_disparities,
                  &rrev, cost->data<float>() + static_cast<size_t>(y) * width * num_disparities);
    }
    progress.Add(y1 - y0);
  });
  progress.Finish();
}

void LspCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeLspCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                 options_, &frame->cost);
}

// --- combinations ---------------------------------------------------------------------------

void ComputeLspAdCost(const Context& context, const Image& left, const Image& right, int min_disparity,
                      int num_disparities, const LspAdOptions& options, CostVolume* cost) {
  ThrowIfInvalid(options, "lsp_ad");
  CheckPair(left, right, num_disparities, "lsp_ad");
  ComputeLspCost(context, left, right, min_disparity, num_disparities, options, cost);
  const int width = left.width(), channels = left.channels();
  std::vector<cv::Mat> lp, rp;
  cv::split(left.pixels, lp);
  cv::split(right.pixels, rp);
  const float channel_count = static_cast<float>(channels);
  ParallelFor(0, left.height(), kRowGrain, [&](int y0, int y1) {
    std::vector<float> rrev(static_cast<size_t>(channels) * width);
    for (int y = y0; y < y1; ++y) {
      for (int c = 0; c < channels; ++c) {
        const float* src = rp[c].ptr<float>(y);
        for (int j = 0; j < width; ++j) rrev[static_cast<size_t>(c) * width + j] = src[width - 1 - j];
      }
      for (int x = 0; x < width; ++x) {
        float* out = cost->pixel<float>(y, x);
        int kb, ke;
        ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
        const int base = width - 1 - x + min_disparity;
        for (int k = kb; k < ke; ++k) {
          float sum = 0.0f;
          for (int c = 0; c < channels; ++c) {
            sum += std::fabs(lp[c].ptr<float>(y)[x] - rrev[static_cast<size_t>(c) * width + base + k]);
          }
          out[k] += options.ad_weight * std::min(sum / channel_count, options.ad_trunc);
        }
      }
    }
  });
  cost->set_cost_bound(options.descriptor_length() + options.ad_weight * options.ad_trunc);
}

void ComputeLspCensusCost(const Context& context, const Image& left, const Image& right,
                          int min_disparity, int num_disparities, const LspCensusOptions& options,
                          CostVolume* cost) {
  ThrowIfInvalid(options, "lsp_census");
  CheckPair(left, right, num_disparities, "lsp_census");
  if (left.width() < options.window_w || left.height() < options.window_h) {
    throw InvalidArgument("lsp_census: image of " + std::to_string(left.width()) + "x" +
                          std::to_string(left.height()) + " is smaller than the " +
                          std::to_string(options.window_w) + "x" + std::to_string(options.window_h) +
                          " Census window");
  }
  ComputeLspCost(context, left, right, min_disparity, num_disparities, options, cost);
  census::CensusDescriptors lc, rc;
  census::CensusTransform(context, left.Gray(), options.window_w, options.window_h, &lc);
  census::CensusTransform(context, right.Gray(), options.window_w, options.window_h, &rc);
  CostVolume hamming;
  census::HammingCostVolume(context, lc, rc, min_disparity, num_disparities, &hamming);
  const size_t n = cost->num_elements();
  float* c = cost->data<float>();
  const uint8_t* h = hamming.data<uint8_t>();
  const float weight = options.census_weight;
  ParallelFor(0, left.height(), kRowGrain, [&](int y0, int y1) {
    const size_t per_row = n / left.height();
    for (size_t i = y0 * per_row; i < y1 * per_row; ++i) {
      if (c[i] != FLT_MAX) c[i] += weight * static_cast<float>(h[i]);
    }
  });
  cost->set_cost_bound(options.descriptor_length() + weight * lc.num_bits);
}

// The metric's l1/l2 restriction is the schema's choice list (LspKeys); the Census window's
// 1x1 rule is CensusOptions'.
bool LspAdOptions::IsValid(std::string* error) const { return Schema().Check(*this, error) && ListRulesHold(error); }

bool LspCensusOptions::IsValid(std::string* error) const {
  if (!Schema().Check(*this, error) || !ListRulesHold(error)) return false;
  census::CensusOptions c;
  c.window_w = window_w;
  c.window_h = window_h;
  return c.IsValid(error);
}

namespace {

// The lsp keys on a derived options struct (LspAdOptions, LspCensusOptions).
template <typename O>
OptionsSchema<O> LspKeys() {
  return OptionsSchema<O>()
      .template Choice<LspFeatures>("features", &O::features,
                                    {{"gray", LspFeatures::kGray}, {"color", LspFeatures::kColor}, {"raw", LspFeatures::kRaw}},
                                    "LSP feature vector: gray, color or raw (see lsp)")
      .Int("k", &O::kernel, "LSP window side").Range(3, 7).Odd()
      .String("dilations", &O::dilations, "LSP dilations separated by ':' or '/', each 1..32")
      .template Choice<LspMetric>("metric", &O::metric, {{"l1", LspMetric::kL1}, {"l2", LspMetric::kL2}},
                                  "LSP descriptor distance: l1 or l2")
      .Int("mean_r", &O::mean_r, "box radius of the local mean").Range(1, 15)
      .Float("eps", &O::eps, "norm floor in 8-bit intensity units").Above(0);
}

}  // namespace

OptionsSchema<LspAdOptions> LspAdOptions::Schema() {
  return LspKeys<LspAdOptions>()
      .Float("ad_weight", &LspAdOptions::ad_weight, "weight of the AD term (per 8-bit intensity unit)").Min(0)
      .Float("ad_trunc", &LspAdOptions::ad_trunc, "truncation of the AD term, 8-bit intensity units").Above(0);
}

OptionsSchema<LspCensusOptions> LspCensusOptions::Schema() {
  return LspKeys<LspCensusOptions>()
      .Float("census_weight", &LspCensusOptions::census_weight, "weight of the Census Hamming distance").Min(0)
      .Int("w", &LspCensusOptions::window_w, "Census window width").Range(1, 9).Odd()
      .Int("h", &LspCensusOptions::window_h, "Census window height").Range(1, 9).Odd();
}

void LspAdCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeLspAdCost(context, frame->left, frame->right, frame->min_disparity, frame->num_disparities(),
                   options_, &frame->cost);
}

void LspCensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeLspCensusCost(context, frame->left, frame->right, frame->min_disparity,
                       frame->num_disparities(), options_, &frame->cost);
}

void RegisterLspCostStages(StageRegistry* registry) {
  registry->BeginModule("lsp_cost");
  registry->Register<LspCostStage, LspAdCostStage, LspCensusCostStage>();
}

}  // namespace stereo::lsp
