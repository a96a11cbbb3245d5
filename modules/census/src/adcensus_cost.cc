// adcensus: Mei et al. 2011 combination of colour AD and Census Hamming distance.
#include <cmath>
#include <vector>

#include "cost_common.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

namespace stereo::census {
namespace {

// True when every intensity is a whole number (8-bit sources): then the colour AD sum is an
// integer in [0, 255 * channels] and its exp term can be tabulated exactly.
bool IsIntegral(const cv::Mat& pixels) {
  for (int y = 0; y < pixels.rows; ++y) {
    const float* row = pixels.ptr<float>(y);
    for (int i = 0; i < pixels.cols * pixels.channels(); ++i) {
      if (row[i] != std::floor(row[i]) || row[i] < 0.0f || row[i] > 255.0f) return false;
    }
  }
  return true;
}

}  // namespace

void ComputeAdCensusCost(const Context& context, const Image& left, const Image& right,
                         int min_disparity, int num_disparities, const AdCensusOptions& options,
                         CostVolume* cost) {
  CheckPair(left, right, num_disparities, "adcensus");
  CheckWindow(left, options.window_w, options.window_h, "adcensus");
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("adcensus: " + error);
  const int width = left.width(), height = left.height(), channels = left.channels();
  const size_t pixels = static_cast<size_t>(width) * height;
  const int words = (options.window_w * options.window_h - 1 + 63) / 64;
  CheckMemoryBudget(context, pixels * num_disparities * sizeof(float) + 2 * pixels * sizeof(uint64_t) * words,
                    "adcensus cost volume " + std::to_string(width) + "x" + std::to_string(height) + "x" +
                        std::to_string(num_disparities) + " float32 plus descriptors");
  CensusDescriptors ld, rd;
  CensusTransform(context, left.Gray(), options.window_w, options.window_h, &ld);
  CensusTransform(context, right.Gray(), options.window_w, options.window_h, &rd);
  PrepareVolume(context, width, height, min_disparity, num_disparities, CostType::kF32, "adcensus", cost);
  const std::vector<cv::Mat> lp = Planes(left), rp = Planes(right);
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
  // The Census term takes at most 81 values: tabulate it once.
  std::vector<float> census_term(ld.num_bits + 1);
  for (int h = 0; h <= ld.num_bits; ++h) {
    census_term[h] = 1.0f - std::exp(-static_cast<float>(h) / options.lambda_census);
  }

  ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
    std::vector<float> crev;
    std::vector<uint64_t> drev(static_cast<size_t>(words) * width);
    for (int y = y0; y < y1; ++y) {
      ReversedRows(rp, y, &crev);
      for (int w = 0; w < words; ++w) {
        for (int j = 0; j < width; ++j) drev[static_cast<size_t>(w) * width + j] = rd.row(w, y)[width - 1 - j];
      }
      for (int x = 0; x < width; ++x) {
        float* out = cost->pixel<float>(y, x);
        int kb, ke;
        ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
        FillOutside(out, kb, ke, num_disparities, worst);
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
  });
}

void AdCensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeAdCensusCost(context, frame->left, frame->right, frame->min_disparity,
                      frame->num_disparities(), options_, &frame->cost);
}

}  // namespace stereo::census
