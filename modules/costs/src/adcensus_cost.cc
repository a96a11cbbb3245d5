// adcensus: Mei et al. 2011 combination of colour AD and Census Hamming distance.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "stereo/support/cost_common.h"
#include "stereo/census/census_costs.h"
#include "stereo/costs/adcensus.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/progress.h"
#include "stereo/core/simd.h"
#include "adcensus_row.h"

namespace stereo::costs {
namespace {

// True when every intensity is a whole number (8-bit sources): then the colour AD sum is an
// integer in [0, 255 * channels] and its exp term can be tabulated exactly.
bool IsIntegral(const cv::Mat& pixels) {
  const bool avx512 = ActiveSimd() == SimdLevel::kAvx512;
  for (int y = 0; y < pixels.rows; ++y) {
    const float* row = pixels.ptr<float>(y);
    if (avx512) {
      if (!adcensus_internal::WholeNumbersAvx512(row, pixels.cols * pixels.channels())) return false;
      continue;
    }
    for (int i = 0; i < pixels.cols * pixels.channels(); ++i) {
      if (row[i] != std::floor(row[i]) || row[i] < 0.0f || row[i] > 255.0f) return false;
    }
  }
  return true;
}

// One row of the integral-image path, scalar form (the AVX2 and AVX-512 ones: adcensus_row.h):
// intensities as ints, so the AD sum is exact integer
// arithmetic (the same value the float path computes for whole numbers) and indexes the table
// directly. C channels and Words descriptor words are compile-time constants so the per-disparity
// loop has no inner loops. lrow[c][x] / rrev[c][j] as in ReversedRows; ldesc[w][x] / rdesc[w][j]
// likewise (rdesc reversed).
template <int C, int Words>
void IntegralRow(int width, int min_disparity, int num_disparities, const int32_t* lrow,
                 const int32_t* rrev, const uint64_t* ldesc, const uint64_t* rdesc,
                 const float* ad_term, const float* census_term, float worst, float* out_row) {
  for (int x = 0; x < width; ++x) {
    float* out = out_row + static_cast<size_t>(x) * num_disparities;
    int kb, ke;
    const int base = adcensus_internal::PreparePixel(x, width, min_disparity, num_disparities, worst, out, &kb, &ke);
    int k = kb;
    for (; k < ke; ++k) {
      out[k] = adcensus_internal::CellCost<C, Words>(width, x, base + k, lrow, rrev, ldesc, rdesc,
                                                     ad_term, census_term);
    }
  }
}

// Row y's operands of the integral path (layout in adcensus_row.h): intensities as ints, the
// right row and its descriptors reversed. The sizes come by value: read through the loop body's
// captured references, every int store might alias them, so each was reloaded per value copied.
// (GCC's -O2 vectoriser still leaves these loops scalar; unrolled vector forms measured no gain,
// the copies wait on the previous row's volume stores either way.)
void PrepareIntegralRow(int y, int width, const std::vector<cv::Mat>& lp, const std::vector<cv::Mat>& rp,
                        const census::CensusDescriptors& ld, const census::CensusDescriptors& rd,
                        int32_t* lrow, int32_t* rrev, uint64_t* ldesc, uint64_t* rdesc) {
  for (size_t c = 0; c < lp.size(); ++c) {
    const float* l = lp[c].ptr<float>(y);
    const float* r = rp[c].ptr<float>(y);
    int32_t* lc = lrow + c * width;
    int32_t* rc = rrev + c * width + width - 1;
    for (int x = 0; x < width; ++x) {
      lc[x] = static_cast<int32_t>(l[x]);
      rc[-x] = static_cast<int32_t>(r[x]);
    }
  }
  for (int w = 0; w < ld.num_words; ++w) {
    const uint64_t* l = ld.row(w, y);
    const uint64_t* r = rd.row(w, y);
    uint64_t* lw = ldesc + static_cast<size_t>(w) * width;
    uint64_t* rw = rdesc + static_cast<size_t>(w) * width + width - 1;
    for (int x = 0; x < width; ++x) {
      lw[x] = l[x];
      rw[-x] = r[x];
    }
  }
}

using adcensus_internal::IntegralRowFn;

IntegralRowFn PickIntegralRow(int channels, int words, int census_bits) {
  if (ActiveSimd() == SimdLevel::kAvx512) {
    if (IntegralRowFn fn = adcensus_internal::IntegralRowAvx512(channels, words, census_bits)) return fn;
  }
  if (ActiveSimd() >= SimdLevel::kAvx2) {
    if (IntegralRowFn fn = adcensus_internal::IntegralRowAvx2(channels, words)) return fn;
  }
  if (channels == 1) return words == 1 ? IntegralRow<1, 1> : IntegralRow<1, 2>;
  return words == 1 ? IntegralRow<3, 1> : IntegralRow<3, 2>;
}

}  // namespace

bool AdCensusOptions::IsValid(std::string* error) const {
  return Schema().Check(*this, error) && census::WindowIsNotSinglePixel(window_w, window_h, error);
}

void ComputeAdCensusCost(const Context& context, const Image& left, const Image& right,
                         int min_disparity, int num_disparities, const AdCensusOptions& options,
                         CostVolume* cost) {
  AdCensusBuffers buffers;
  ComputeAdCensusCost(context, left, right, min_disparity, num_disparities, options, cost, &buffers);
}

void ComputeAdCensusCost(const Context& context, const Image& left, const Image& right,
                         int min_disparity, int num_disparities, const AdCensusOptions& options,
                         CostVolume* cost, AdCensusBuffers* buffers) {
  support::CheckPair(left, right, num_disparities, "adcensus");
  support::CheckWindow(left, options.window_w, options.window_h, "adcensus");
  ThrowIfInvalid(options, "adcensus");
  const int width = left.width(), height = left.height(), channels = left.channels();
  const size_t pixels = static_cast<size_t>(width) * height;
  const int words = (options.window_w * options.window_h - 1 + 63) / 64;
  CheckMemoryBudget(context, pixels * num_disparities * sizeof(float) + 2 * pixels * sizeof(uint64_t) * words,
                    "adcensus cost volume " + std::to_string(width) + "x" + std::to_string(height) + "x" +
                        std::to_string(num_disparities) + " float32 plus descriptors");
  census::CensusDescriptors& ld = buffers->left_descriptors;
  census::CensusDescriptors& rd = buffers->right_descriptors;
  census::CensusTransform(context, left.Gray(), options.window_w, options.window_h, &ld);
  census::CensusTransform(context, right.Gray(), options.window_w, options.window_h, &rd);
  support::PrepareVolume(context, width, height, min_disparity, num_disparities, CostType::kF32, "adcensus", cost);
  // cv::split reuses the planes' buffers when their size and type match.
  cv::split(left.pixels, buffers->left_planes);
  cv::split(right.pixels, buffers->right_planes);
  const std::vector<cv::Mat>& lp = buffers->left_planes;
  const std::vector<cv::Mat>& rp = buffers->right_planes;
  const float worst = static_cast<float>(cost->WorstValue());
  const float channel_count = static_cast<float>(channels);
  // The AD term of integral images takes at most 766 values: tabulate it, computed exactly as
  // below so that both paths give identical floats. Otherwise (16-bit sources) call exp.
  const bool tabulate_ad = IsIntegral(left.pixels) && IsIntegral(right.pixels);
  std::vector<float> ad_term_of_sum;
  if (tabulate_ad) {
    for (int sum = 0; sum <= 255 * channels; ++sum) {
      ad_term_of_sum.push_back(1.0f - std::exp(-(static_cast<float>(sum) / channel_count) / options.lambda_ad));
    }
  }
  // The Census term takes at most 81 values: tabulate it once (padded with the same formula
  // past num_bits, entries no cell reads, for the vector forms' whole-register loads).
  std::vector<float> census_term(std::max(ld.num_bits + 1, adcensus_internal::kCensusTableEntries));
  for (int h = 0; h < static_cast<int>(census_term.size()); ++h) {
    census_term[h] = 1.0f - std::exp(-static_cast<float>(h) / options.lambda_census);
  }

  ProgressCounter progress(context, height);  // rows of the volume (both paths below)
  if (tabulate_ad && (channels == 1 || channels == 3) && (words == 1 || words == 2)) {
    const IntegralRowFn row_fn = PickIntegralRow(channels, words, ld.num_bits);
    ParallelFor(0, height, support::kRowGrain, [&](int y0, int y1) {
      std::vector<int32_t> lrow(static_cast<size_t>(channels) * width), rrev(lrow.size());
      std::vector<uint64_t> ldesc(static_cast<size_t>(words) * width), rdesc(ldesc.size());
      for (int y = y0; y < y1; ++y) {
        PrepareIntegralRow(y, width, lp, rp, ld, rd, lrow.data(), rrev.data(), ldesc.data(), rdesc.data());
        row_fn(width, min_disparity, num_disparities, lrow.data(), rrev.data(), ldesc.data(),
               rdesc.data(), ad_term_of_sum.data(), census_term.data(), worst, cost->pixel<float>(y, 0));
      }
      progress.Add(y1 - y0);
    });
    progress.Finish();
    return;
  }
  ParallelFor(0, height, support::kRowGrain, [&](int y0, int y1) {
    std::vector<float> crev;
    std::vector<uint64_t> drev(static_cast<size_t>(words) * width);
    for (int y = y0; y < y1; ++y) {
      support::ReversedRows(rp, y, &crev);
      for (int w = 0; w < words; ++w) {
        for (int j = 0; j < width; ++j) drev[static_cast<size_t>(w) * width + j] = rd.row(w, y)[width - 1 - j];
      }
      for (int x = 0; x < width; ++x) {
        float* out = cost->pixel<float>(y, x);
        int kb, ke;
        support::ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
        support::FillOutside(out, kb, ke, num_disparities, worst);
        const int base = width - 1 - x + min_disparity;
        for (int k = kb; k < ke; ++k) {
          float sum = 0.0f;
          for (int c = 0; c < channels; ++c) {
            sum += std::fabs(lp[c].ptr<float>(y)[x] - crev[static_cast<size_t>(c) * width + base + k]);
          }
          int hamming = 0;
          for (int w = 0; w < words; ++w) {
            hamming += __builtin_popcountll(ld.row(w, y)[x] ^ drev[static_cast<size_t>(w) * width + base + k]);
          }
          const float ad_term = tabulate_ad ? ad_term_of_sum[static_cast<int>(sum)]
                                            : 1.0f - std::exp(-(sum / channel_count) / options.lambda_ad);
          out[k] = ad_term + census_term[hamming];
        }
      }
    }
    progress.Add(y1 - y0);
  });
  progress.Finish();
}

void AdCensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  ComputeAdCensusCost(context, frame->left, frame->right, frame->min_disparity,
                      frame->num_disparities(), options_, &frame->cost, &buffers_);
}

}  // namespace stereo::costs
