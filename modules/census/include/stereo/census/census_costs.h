// Census-family costs: census, cs_census (center-symmetric Census); the transforms and the Hamming
// volume are also the building blocks of adcensus (stereo::costs), lsp_census and the fused kernel.
//
// Transforms work on the gray image (Image::Gray(); colour inputs are converted first). Window
// pixels outside the image are replaced by the nearest edge pixel (replicate border), so every
// pixel gets a full descriptor. Descriptors are bit-packed into one uint64 word (<= 64 bits) or
// two (65..80 bits, i.e. 9x9), and the matching cost is the Hamming distance (popcount of XOR).
//
// census / cs_census write uint8 volumes (Hamming distance, at most 80 / 40; out-of-image
// matches hold 255 = WorstValue()).
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::census {

// Largest supported window side; 9x9 has 80 neighbours, i.e. two 64-bit words.
constexpr int kMaxCensusWindow = 9;

// Bit-packed descriptors of every pixel: word w of pixel (x, y) is
// bits[(w * height + y) * width + x] (one plane per word, so rows of a word are contiguous).
struct CensusDescriptors {
  int width = 0, height = 0;
  int num_bits = 0;   // descriptor length
  int num_words = 0;  // 1 or 2
  std::vector<uint64_t> bits;
  const uint64_t* row(int word, int y) const {
    return bits.data() + (static_cast<size_t>(word) * height + y) * width;
  }
  uint64_t* row(int word, int y) { return bits.data() + (static_cast<size_t>(word) * height + y) * width; }
};

// Census transform of a CV_32FC1 image with an odd window_w x window_h window (1..9 each, not 1x1).
// Neighbours are numbered row-major over the window, skipping the centre; bit i (word i / 64,
// bit i % 64) is 1 iff neighbour i is darker than the centre (strictly less).
// Throws InvalidArgument for bad windows or an image smaller than the window.
void CensusTransform(const Context& context, const cv::Mat& gray, int window_w, int window_h,
                     CensusDescriptors* out);

// CensusTransform in ranges of rows, for kernels that interleave it with their own row loop (the
// fused census > sgm > wta kernel): ShapeCensusDescriptors validates (throwing as CensusTransform
// does) and sizes `out`; CensusTransformRows then fills rows [y0, y1) of it (disjoint ranges, in
// any order, from any thread). Shaping and then every row is CensusTransform, bit for bit.
void ShapeCensusDescriptors(const Context& context, const cv::Mat& gray, int window_w, int window_h,
                            CensusDescriptors* out);
void CensusTransformRows(const cv::Mat& gray, int window_w, int window_h, int y0, int y1, CensusDescriptors* out);

// Center-symmetric Census: for the (w*h - 1) / 2 offsets o before the centre (row-major), bit i is
// 1 iff I(p + o_i) < I(p - o_i). Same window rules as CensusTransform.
void CenterSymmetricCensusTransform(const Context& context, const cv::Mat& gray, int window_w,
                                    int window_h, CensusDescriptors* out);

// Hamming-distance volume (uint8, kCost) between left descriptors and right descriptors at x - d,
// for d in [min_disparity, min_disparity + num_disparities); out-of-image matches hold 255.
// Both descriptor sets must have the same size and length (InvalidArgument otherwise).
void HammingCostVolume(const Context& context, const CensusDescriptors& left,
                       const CensusDescriptors& right, int min_disparity, int num_disparities,
                       CostVolume* cost);

// Row y of HammingCostVolume (its W x D costs, disparity innermost, out-of-image matches 255)
// written to out_row, for kernels that consume costs a row at a time instead of a volume (the
// fused census > sgm > wta kernel). The descriptors must pass HammingCostVolume's checks;
// `scratch` is reused between calls. Pixel x's costs go to out_row + x * stride (stride >=
// num_disparities; 0 = num_disparities); the elements between num_disparities and stride are
// left as they were.
void HammingCostRow(const CensusDescriptors& left, const CensusDescriptors& right, int y,
                    int min_disparity, int num_disparities, uint8_t* out_row,
                    std::vector<uint64_t>* scratch, int stride = 0);

// The cross-field rule of every Census window (each side's range is in the options schemas): not
// 1x1. Shared by the options of census, cs_census and the costs that embed a Census (adcensus).
bool WindowIsNotSinglePixel(int window_w, int window_h, std::string* error);

// --- census ---------------------------------------------------------------------------------
// Options of the stages here: units, ranges and meaning in Schema() (see options.h). IsValid adds
// the rule that relates the two sides: the window is not 1x1.
struct CensusOptions {
  int window_w = 9;
  int window_h = 7;  // 9x7: 62 bits, one word
  static OptionsSchema<CensusOptions> Schema() {
    return OptionsSchema<CensusOptions>()
        .Int("w", &CensusOptions::window_w, "window width in pixels").Range(1, 9).Odd()
        .Int("h", &CensusOptions::window_h, "window height in pixels").Range(1, 9).Odd();
  }
  bool IsValid(std::string* error) const;
};

class CensusCostStage : public RegisteredStage<CensusCostStage, CensusOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "census", StageKind::kCost,
      "Census transform (odd window up to 9x9) + Hamming distance; uint8"};
  explicit CensusCostStage(const CensusOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

  const CensusOptions& options() const { return options_; }

 private:
  CensusOptions options_;
  // Descriptor buffers reused across Run() calls (no per-frame allocation), guarded by mutex_.
  mutable std::mutex mutex_;
  mutable CensusDescriptors left_, right_;
};

// --- cs_census ------------------------------------------------------------------------------
struct CsCensusOptions {
  int window_w = 9;
  int window_h = 7;  // 9x7: 31 bits
  static OptionsSchema<CsCensusOptions> Schema() {
    return OptionsSchema<CsCensusOptions>()
        .Int("w", &CsCensusOptions::window_w, "window width in pixels").Range(1, 9).Odd()
        .Int("h", &CsCensusOptions::window_h, "window height in pixels").Range(1, 9).Odd();
  }
  bool IsValid(std::string* error) const;
};

class CsCensusCostStage : public RegisteredStage<CsCensusCostStage, CsCensusOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "cs_census", StageKind::kCost,
      "center-symmetric Census + Hamming distance; uint8"};
  explicit CsCensusCostStage(const CsCensusOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  CsCensusOptions options_;
  // Descriptor buffers reused across Run() calls (no per-frame allocation), guarded by mutex_.
  mutable std::mutex mutex_;
  mutable CensusDescriptors left_, right_;
};

}  // namespace stereo::census
