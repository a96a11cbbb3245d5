// The ablation harness behind `stereo ablate CONFIG.yaml`: a grid of variants (pipelines or
// presets, with sweeps over any stage option) x perturbations of the right image x scenes, run
// resumably with a content-hash cache of finished cells, summarised as paper-style tables
// (rows = variants, columns = EPE, bad-1, bad-2, bad-3, D1-all, runtime, peak memory per dataset).
//
// Config (YAML subset of stereo/core/spec.h, or JSON):
//
//   name: classical                      # optional; a label for the tables
//   datasets: [../../shared/data/middlebury2001, ../../shared/data/kitti2015]
//                                        # scene / dataset / tree folders, relative to the file
//   variants:
//     - sgm                              # a preset or a text spec; its label is the text
//     - {label: lsp-sgm, spec: "lsp > sgm(p1=4,p2=40) > wta"}
//     - label: census-box                # a sweep: one variant per value (cartesian product
//       spec: "census > box > wta"       #   over several keys); label "census-box box.r=2"
//       sweep: {box.r: [2, 4, 8]}        #   key = stage.option (first stage of that name)
//   perturbations: [none, illum(0.6), color(20,0,-20), gain(1.3), gamma(1.5), noise(4), haze(0.4)]
//                                        # optional (default [none]); applied to the right image
//   min_disp: 0                          # optional: override every scene's range
//   max_disp: 64
//
// Perturbations (right image only, 8-bit intensity scale, results clamped to [0, 255]; the
// noise is seeded from the scene name, so every run perturbs identically):
//   none | illum(s): Y channel (BT.601 luma) scaled by s, chroma kept | color(b,g,r): add per
//   channel (gray images: the mean) | gain(g): multiply | gamma(g): 255 * (I/255)^g |
//   noise(sigma): additive Gaussian | haze(a[,airlight=255]): I * (1 - a) + airlight * a
//
// Metrics per cell (stereo::metrics, region "all", the dataset's semantics as in `stereo eval`):
// EPE, bad-1, bad-2, bad-3 (percent), D1-all (percent), plus time_s (pipeline wall time) and
// peak_mib (peak resident memory added during the run, Linux VmHWM). Dataset figures are means
// over its scenes; the "mean" table averages the per-dataset means.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "stereo/core/image.h"
#include "stereo/core/spec.h"

namespace stereo::ablate {

// --- perturbations --------------------------------------------------------------------------
struct Perturbation {
  enum class Kind { kNone, kIllumination, kColor, kGain, kGamma, kNoise, kHaze };
  Kind kind = Kind::kNone;
  std::vector<double> params;
  std::string label;  // canonical text, e.g. "illum(0.6)"
};
// Parses the forms above; throws InvalidArgument naming the text and what was expected.
Perturbation ParsePerturbation(const std::string& text);
// The perturbed copy of a canonical image; `seed` drives the noise.
Image Perturb(const Image& image, const Perturbation& perturbation, uint64_t seed);

// --- config ---------------------------------------------------------------------------------
struct Variant {
  std::string label;
  PipelineSpec spec;
};

struct AblateConfig {
  std::string path;  // the file it came from
  std::string name;
  std::vector<Variant> variants;            // sweeps expanded, labels distinct
  std::vector<std::string> data_roots;      // resolved against the config's folder
  std::vector<Perturbation> perturbations;  // at least one ("none" by default)
  std::optional<int> min_disparity, max_disparity;
};

// Reads and checks a config: FormatError naming file:line:col for syntax and schema mistakes,
// SpecError / InvalidArgument for a bad variant (every spec is built once, so an unknown stage or
// option fails before any scene is run). Stages must be registered (RegisterBuiltinStages).
AblateConfig LoadAblateConfig(const std::string& path);

// --- running --------------------------------------------------------------------------------
struct CellResult {
  std::string row;      // variant label, plus " @ perturbation" when the config has several
  std::string dataset;  // "middlebury2014", ...
  std::string scene;    // SceneRef::name
  std::string key;      // content hash of the cell (16 hex digits)
  double epe = 0, bad1 = 0, bad2 = 0, bad3 = 0, d1 = 0;  // NaN = undefined
  double seconds = 0, peak_mib = 0;
  bool from_cache = false;  // not serialised
  // With AblateOptions::keep_images: PNG bytes of the colourised disparity and of the error map
  // (io::ColorizeDisparity over the searched range, io::ErrorMap at 2 px), at most 400 px wide.
  // Not in the JSON; the cache keeps them as <key>.disp.png / <key>.err.png.
  std::string disparity_png, error_png, left_png;
  // With keep_images, for variants with a learned self-reassembling refinement (csr, dsr,
  // lac_gwcnet with refine=csr|dsr): the paper's Figure 5, the K neighbours of four pixels drawn
  // over the left image (StereoFrame::sampling); empty for other variants. Cached as <key>.nbr.png.
  std::string sampling_png;
};

struct AblateRun {
  std::vector<std::string> rows;  // in config order (variants outer, perturbations inner)
  std::vector<CellResult> cells;  // sorted by (dataset, row order, scene)
};

struct AblateOptions {
  std::string cache_dir;   // one JSON file per finished cell, named by its key; empty = no cache
  int shard_index = 0, shard_count = 1;  // cells with index % count == index (grid order)
  int num_threads = -1;
  size_t max_memory_bytes = 0;
  // After every cell: done / total and the result (from the cache or just computed).
  std::function<void(size_t done, size_t total, const CellResult& cell)> progress;
  bool keep_images = false;  // fill CellResult's PNGs (for WriteReport)
  bool IsValid(std::string* error) const;
};

// Discovers the scenes, runs (or loads from the cache) every cell of this shard. A cell's key
// hashes the canonical spec text, the bytes of every weights=FILE the spec names, the
// perturbation, the disparity overrides and the bytes of the scene's files, so a changed input
// never reuses a stale result. Cache files are written atomically. Throws like `stereo eval`.
AblateRun RunAblation(const AblateConfig& config, const AblateOptions& options);

// Union of shard runs (rows in first-seen order); a cell present twice must agree, else
// FormatError.
AblateRun MergeAblations(const std::vector<AblateRun>& runs);

enum class TableFormat { kMarkdown, kCsv, kJson };
// Markdown: one table per dataset (rows = variants, columns = metrics) and a "mean over
// datasets" table; CSV: "dataset,row,metric,value"; JSON: {"format": "stereo-ablate-results",
// "version": 1, "rows": [...], "cells": [...], "summary": [...]}. timing = false leaves out
// time_s and peak_mib everywhere, so the output depends on the results alone.
std::string RenderAblation(const AblateRun& run, TableFormat format, bool timing);
// Reads the JSON form (RenderAblation kJson, timing or not) back; FormatError naming the file.
AblateRun ReadAblationResults(const std::string& path);

// One self-contained HTML page, DIR/index.html (written atomically; DIR is created): the
// tables, then per scene the left image and, side by side, every row's colourised disparity and
// error map (base64 PNGs, so the page has no external references), and for variants with CSR /
// DSR their neighbour picture (Figure 5). A script on the page checks
// on load that every image decoded and writes "images: N decoded, M failed" into #check.
// The run must come from RunAblation with keep_images (InvalidArgument otherwise).
void WriteReport(const AblateRun& run, const std::string& dir);

// FNV-1a 64 of `bytes`, as 16 lower-case hex digits (the cache key function).
std::string HashHex(const std::string& bytes);

}  // namespace stereo::ablate
