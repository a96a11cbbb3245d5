// Evaluation metrics with the exact semantics of the official benchmark tools.
//
//   DisparityMap est = ..., gt = io::ReadDisparity("disp0GT.pfm");
//   metrics::EvaluationMasks masks;
//   masks.nonoccluded = io::ReadImageRaw("mask0nocc.png");        // CV_8UC1, 255 = non-occluded
//   metrics::MetricsOptions options;
//   options.semantics = metrics::Semantics::kMiddlebury;
//   options.max_disparity = calib.ndisp;
//   metrics::SceneMetrics m = metrics::Evaluate(est, gt, masks, options);
//   // m.nonoccluded.bad[2] = "bad 2.0" of the non-occluded region, in percent.
//
// Pixels, regions and counting (every semantics):
//   * A ground-truth pixel is known when it is finite (NaN/INF = unknown); unknown pixels are
//     skipped everywhere: they belong to no region and count in no denominator.
//   * An estimate is valid when it is finite. The error of a pixel is |est - gt|, computed in
//     float like the official tools, after the semantics' treatment of the estimate (below).
//   * Regions: all = every known pixel; nonoccluded / occluded = known pixels whose
//     masks.nonoccluded value is / is not 255 (only when that mask is given); foreground /
//     background = known pixels whose masks.object_map value is non-zero / zero (only when given);
//     sparse_all / sparse_nonoccluded = the pixels of all / nonoccluded whose ORIGINAL estimate is
//     valid (KITTI's "estimated pixels only" figures; identical for every semantics since no
//     pixel there is invalid, but Middlebury clipping still applies).
//   * Resolution: every error is multiplied by MetricsOptions::error_scale (1 by default) before
//     it is compared, averaged or reported, so that figures can be given in the pixels of another
//     resolution (the MiddEval3 website scores H and Q results in full-resolution pixels: scale 2
//     and 4, so Q's "bad 2.0" is an error > 0.5 Q pixels and its avgerr is 4x the Q-pixel mean).
//   * bad-t: error > t (an error equal to t is not bad). D1 (KITTI outlier): error > 3 px AND
//     error > 5% of |gt| (both strict; the 5% test is scale-free). Both in percent. KITTI 2012's
//     Out-Noc / Out-All at t px are bad-t of the nonoccluded / all regions under kKitti.
//   * a90: the 90% quantile of the pixel errors: with the errors sorted ascending e_1..e_n, it is
//     e_k with k = ceil(0.9 n), i.e. the smallest e such that at least 90% of the pixels have an
//     error <= e.
//   * invalid: percent of the region's known pixels whose original estimate is invalid;
//     density = 100 - invalid (percent of known pixels with a valid estimate).
//   * A region without pixels has num_pixels = 0 and NaN figures; so does a figure whose
//     denominator is 0 (e.g. epe of a Middlebury region where every estimate is invalid).
//
// Semantics:
//   kMiddlebury (MiddEval3 evaldisp): when max_disparity > 0 every valid estimate is first
//     clipped to [0, max_disparity]; with round_estimates (calib.txt isint=1) it is then rounded
//     to the nearest integer (halves away from zero, evaldisp's round()). Invalid estimates are excluded from epe ("avgerr") and rms
//     (both averaged over the valid estimates) but count as bad in every bad-t and in D1
//     ("total bad", percent of all known pixels); for a90 they count as infinitely wrong, so a90
//     is +INF when more than 10% of the region is invalid.
//   kKitti (KITTI 2012/2015 devkit): invalid estimates are first filled by the devkit's background
//     interpolation (see InterpolateBackground); then every known pixel has an error, and epe,
//     rms, a90, bad-t and D1 are over all known pixels of the region. invalid / density still
//     refer to the original estimate; the sparse_* regions give the devkit's figures over the
//     originally valid pixels only. max_disparity is ignored. Negative estimates (which a KITTI
//     PNG cannot hold) are scored as they are.
//   kPlain (SceneFlow-style): epe, rms, a90, bad-t and D1 over the known pixels with a valid
//     estimate only; invalid estimates are only counted in `invalid`. max_disparity is ignored.
#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/disparity_map.h"

namespace stereo::metrics {

struct EvaluationMasks {
  // CV_8UC1, same size as the GT: 255 = non-occluded, any other value = occluded.
  // Empty = unknown: no nonoccluded / occluded figures.
  cv::Mat nonoccluded;
  // CV_8UC1, same size as the GT (KITTI obj_map): non-zero = foreground object.
  // Empty = none: no foreground / background figures.
  cv::Mat object_map;
  // Optional, with `nonoccluded` only (KITTI disp_noc / disp_noc_0): the nonoccluded and
  // sparse_nonoccluded regions are scored against these values instead of the GT's, as the KITTI
  // devkits score Out-Noc / D1-noc against disp_noc (whose values differ from disp_occ on ~0.3% of
  // the pixels, by up to ~0.5 px). CV_32FC1 of the GT's size; where it is invalid the GT is used.
  DisparityMap nonoccluded_ground_truth;
};

enum class Semantics { kMiddlebury, kKitti, kPlain };
// "middlebury", "kitti", "plain".
const char* SemanticsName(Semantics semantics);
// Inverse of SemanticsName; InvalidArgument naming the word and the accepted ones.
Semantics ParseSemantics(const std::string& name);

struct MetricsOptions {
  Semantics semantics = Semantics::kPlain;  // which benchmark's rules (see the top of this file)
  // Thresholds t of the bad-t figures, pixels, each finite and > 0; any number of them (may be
  // empty). Middlebury reports 0.5, 1, 2, 4; KITTI's "Out-Noc/Out-All" use 2..5.
  std::vector<float> bad_thresholds = {0.5f, 1.0f, 2.0f, 3.0f, 4.0f};
  // kMiddlebury only: clip valid estimates to [0, max_disparity] (Middlebury: calib ndisp,
  // pixels, >= 0). 0 = no clipping at all.
  float max_disparity = 0.0f;
  // kMiddlebury only: round valid estimates (after clipping) to integers, as evaldisp does for
  // scenes whose calib.txt says isint=1. Rounding happens at the evaluated resolution, i.e.
  // against the GT given (evaldisp run on that resolution's GT does the same).
  bool round_estimates = false;
  // Factor applied to every error (see "Resolution" above), finite and > 0; 1 = the evaluated
  // resolution's pixels. MiddEval3: 1 / 2 / 4 for F / H / Q (datasets::MetricsOptionsOf).
  float error_scale = 1.0f;
  bool IsValid(std::string* error) const;
};

struct RegionMetrics {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  size_t num_pixels = 0;        // known GT pixels in the region
  size_t num_estimated = 0;     // of those, pixels whose original estimate is valid
  size_t num_error_pixels = 0;  // denominator of epe and rms (semantics-dependent)
  size_t num_rate_pixels = 0;   // denominator of bad and d1 (semantics-dependent)
  double epe = kNaN;            // mean absolute error, pixels
  double rms = kNaN;            // root mean squared error, pixels
  double a90 = kNaN;            // 90% error quantile, pixels (+INF possible for kMiddlebury)
  std::vector<double> bad;      // percent, one per MetricsOptions::bad_thresholds entry
  double d1 = kNaN;             // KITTI outliers, percent
  double invalid = kNaN;        // percent of num_pixels with an invalid original estimate
  double density = kNaN;        // percent of num_pixels with a valid original estimate
};

struct SceneMetrics {
  RegionMetrics all, nonoccluded, occluded, foreground, background;
  RegionMetrics sparse_all, sparse_nonoccluded;
  bool has_occlusion_mask = false;  // nonoccluded / occluded / sparse_nonoccluded are filled
  bool has_object_map = false;      // foreground / background are filled
  std::vector<float> bad_thresholds;  // the thresholds the `bad` vectors refer to
  size_t num_scenes = 1;              // > 1 for aggregates
};

// --- Masks ------------------------------------------------------------------------------------
// Reads a mask file (8-bit gray, or palette/colour with equal channels, e.g. Middlebury v2
// nonocc.png, MiddEval3 mask0nocc.png, KITTI obj_map.png) as CV_8UC1. IoError / FormatError
// like io::ReadImage; FormatError for 16-bit files or channels that differ.
cv::Mat ReadMask(const std::string& path);
// Non-occlusion mask from a GT defined only on non-occluded pixels (KITTI disp_noc, evaluated
// against disp_occ): 255 where it is valid, 128 elsewhere.
cv::Mat NonoccludedMaskFromGroundTruth(const DisparityMap& nonoccluded_ground_truth);
// Non-occlusion mask from an occlusion map (CV_8UC1, SceneFlow/STTR style, non-zero = occluded):
// 255 where the map is 0, 128 elsewhere.
cv::Mat NonoccludedMaskFromOcclusion(const cv::Mat& occlusion);

// Evaluates one estimate against its ground truth. Throws InvalidArgument for invalid options,
// maps that are not CV_32FC1, or masks whose size/type do not match the GT.
SceneMetrics Evaluate(const DisparityMap& estimate, const DisparityMap& ground_truth,
                      const EvaluationMasks& masks, const MetricsOptions& options);

// The KITTI devkit's background interpolation, as the devkit runs it before scoring:
//   1. each row, left to right: a run of invalid pixels with a valid pixel on both sides takes
//      the smaller (farther) of those two neighbours; a run touching the left border takes the
//      row's first valid value, one touching the right border the row's last valid value;
//   2. then each column: pixels above the column's first valid pixel take its value, pixels
//      below the column's last valid pixel take that one.
// Pixels still invalid after that (an all-invalid row between valid rows, or an all-invalid map)
// get -1, the devkit's "invalid" value, which it then scores as an ordinary disparity.
DisparityMap InterpolateBackground(const DisparityMap& estimate);

// --- Aggregation over scenes ------------------------------------------------------------------
// Both require every scene to use the same bad_thresholds (InvalidArgument otherwise, or when
// `scenes` is empty). Pixel counts are summed; has_* is true when any scene has the mask.
//
// Mean of the per-scene figures (the Middlebury/KITTI table average): each figure is averaged
// over the scenes where its region has pixels and the figure is defined (not NaN).
SceneMetrics MeanOverScenes(const std::vector<SceneMetrics>& scenes);
// Pixel-weighted (pooled) figures: bad, d1, epe and rms pooled exactly, as if all scenes were
// one image (weights num_rate_pixels resp. num_error_pixels; rms as the root of the pooled mean
// square); invalid and density weighted by num_pixels. a90 cannot be pooled from per-scene
// figures: it is the num_pixels-weighted mean of the per-scene a90 values (an approximation).
SceneMetrics PixelWeightedOverScenes(const std::vector<SceneMetrics>& scenes);

// --- Table columns ----------------------------------------------------------------------------
enum class Region { kAll, kNonoccluded, kOccluded, kForeground, kBackground, kSparseAll, kSparseNonoccluded };
// "all", "noc", "occ", "fg", "bg", "sparse_all", "sparse_noc".
const char* RegionName(Region region);
const RegionMetrics& GetRegion(const SceneMetrics& scene, Region region);
// The regions that are filled for this scene, in the order of the enum.
std::vector<Region> AvailableRegions(const SceneMetrics& scene);
// Column names for one region: "epe", "rms", "a90", "bad<t>" per threshold (t printed with %g:
// "bad0.5", "bad1", "bad2"), "d1", "invalid", "density". MetricValues gives the numbers in the
// same order.
std::vector<std::string> MetricNames(const std::vector<float>& bad_thresholds);
std::vector<double> MetricValues(const RegionMetrics& region);

}  // namespace stereo::metrics
