// The classical LSP cost (stereo::lsp_cost): LaC's Local Similarity Pattern computed directly on
// image features, used as a matching cost like Census. No CNN engine involved.
//
// Features. Per pixel a vector f(p) of F channels (FeatureMaps), or any multi-channel map given
// as CV_32FC1 planes:
//   gray  (default): [I - box(I), gx, gy]                          F = 3
//   color:           [C_c - box(C_c) for every channel c, gx, gy]  F = channels + 2
//   raw:             the image channels as they are (cosine of colours; F = 1 is degenerate)
// I = Image::Gray(), box = mean over the (2 * mean_r + 1)^2 window, gx = (I(x+1) - I(x-1)) / 2,
// gy likewise; outside the image the nearest edge pixel is used (replicate border) everywhere.
// Centring and gradients make the pattern invariant to a gain and an offset of the intensities.
//
// Descriptor. For every dilation r (in list order) and every offset o of the k x k window
// (row-major, centre skipped), with q = clamp(p + r * o) (replicate border):
//   s(p, r, o) = <f(p), f(q)> / max(|f(p)| * |f(q)|, eps^2)        in [-1, 1]
// M = (k * k - 1) * num_dilations entries (default 8 * 4 = 32), entry index
// m = dilation_index * (k * k - 1) + neighbour_index. Unlike Census it keeps magnitudes, works on
// colour and is differentiable in f.
//
// Matching cost between left descriptor a (pixel x) and right descriptor b (pixel x - d):
//   l1:      C = 0.5 * sum_m |a_m - b_m|                 in [0, M]   float32
//   l2:      C = 0.25 * sum_m (a_m - b_m)^2              in [0, M]   float32
//   hamming: bits a_m > tau, b_m > tau; C = popcount(xor) in [0, M]  uint8 (M <= 128)
// so all three are on the scale of a Hamming distance over M bits and SGM's census penalties
// carry over. The volume's cost_bound() is M. Out-of-image matches hold WorstValue().
//
// Combinations (Mei-style mixing, here as a plain weighted sum on the LSP scale, float32):
//   lsp_ad:     C = C_lsp + ad_weight * min(mean_c |L_c - R_c|, ad_trunc)
//   lsp_census: C = C_lsp + census_weight * Hamming(Census_w x h)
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
#include "stereo/core/registry.h"
#include "stereo/core/stage.h"

namespace stereo::lsp {

enum class LspFeatures { kGray, kColor, kRaw };
enum class LspMetric { kL1, kL2, kHamming };

struct LspCostOptions {
  // Units, ranges and meaning of each field: Schema() (lsp_descriptor.cc), also printed by
  // `stereo stages lsp`. IsValid adds the rules ranges cannot state (ListRulesHold()).
  LspFeatures features = LspFeatures::kGray;  // see above
  int kernel = 3;
  std::string dilations = "1:2:4:8";
  LspMetric metric = LspMetric::kL1;
  float tau = 0.0f;
  int mean_r = 4;
  float eps = 1e-3f;
  bool IsValid(std::string* error) const;
  // The dilation list parses, has 1..8 entries each in 1..32, and hamming fits 128 entries.
  bool ListRulesHold(std::string* error) const;
  // The dilations as numbers; throws InvalidArgument when the text is malformed.
  std::vector<int> DilationList() const;
  int descriptor_length() const;  // M = (k * k - 1) * number of dilations
  static OptionsSchema<LspCostOptions> Schema();
};

// Feature planes (CV_32FC1 each, image size) of a canonical image; see the header comment.
std::vector<cv::Mat> FeatureMaps(const Image& image, LspFeatures features, int mean_r);

// LSP descriptors of a multi-channel map: M planes (CV_32FC1), plane m = entry m of every pixel.
// All planes must be non-empty CV_32FC1 of one size; throws InvalidArgument otherwise or when
// the options are invalid. Thread-count independent.
struct LspDescriptors {
  int width = 0, height = 0;
  std::vector<cv::Mat> planes;  // M planes
};
void ComputeLspDescriptors(const Context& context, const std::vector<cv::Mat>& features,
                           const LspCostOptions& options, LspDescriptors* out);

// The cost volume between left and right descriptors for [min_disparity, min_disparity + n):
// float32 for l1 / l2, uint8 for hamming (see above). Throws InvalidArgument on mismatched
// descriptors or an empty range, ResourceError over the memory budget.
void LspCostVolume(const Context& context, const LspDescriptors& left, const LspDescriptors& right,
                   int min_disparity, int num_disparities, const LspCostOptions& options,
                   CostVolume* cost);

// Whole stage: features, descriptors and volume of a stereo pair.
void ComputeLspCost(const Context& context, const Image& left, const Image& right, int min_disparity,
                    int num_disparities, const LspCostOptions& options, CostVolume* cost);

class LspCostStage : public RegisteredStage<LspCostStage, LspCostOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "lsp", StageKind::kCost,
      "Local Similarity Pattern (LaC) on image features: cosine similarities to dilated neighbours, "
      "l1/l2 (float32) or sign-quantised hamming (uint8)"};
  explicit LspCostStage(const LspCostOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  LspCostOptions options_;
};

// --- lsp_ad / lsp_census --------------------------------------------------------------------
// Both take every lsp option (the LSP part; its metric must be l1 or l2) plus their own.
struct LspAdOptions : LspCostOptions {
  float ad_weight = 0.1f;  // see Schema()
  float ad_trunc = 20.0f;
  bool IsValid(std::string* error) const;
  static OptionsSchema<LspAdOptions> Schema();
};

struct LspCensusOptions : LspCostOptions {
  float census_weight = 0.5f;  // see Schema()
  int window_w = 9;
  int window_h = 7;
  bool IsValid(std::string* error) const;
  static OptionsSchema<LspCensusOptions> Schema();
};

void ComputeLspAdCost(const Context& context, const Image& left, const Image& right, int min_disparity,
                      int num_disparities, const LspAdOptions& options, CostVolume* cost);
void ComputeLspCensusCost(const Context& context, const Image& left, const Image& right,
                          int min_disparity, int num_disparities, const LspCensusOptions& options,
                          CostVolume* cost);

class LspAdCostStage : public RegisteredStage<LspAdCostStage, LspAdOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "lsp_ad", StageKind::kCost,
      "lsp + weighted truncated colour AD (the lsp+ad combination); float32"};
  explicit LspAdCostStage(const LspAdOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  LspAdOptions options_;
};

class LspCensusCostStage : public RegisteredStage<LspCensusCostStage, LspCensusOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "lsp_census", StageKind::kCost,
      "lsp + weighted Census Hamming distance (the lsp+census combination); float32"};
  explicit LspCensusCostStage(const LspCensusOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  LspCensusOptions options_;
};

// Registers lsp, lsp_ad and lsp_census.
void RegisterLspCostStages(StageRegistry* registry);

}  // namespace stereo::lsp
