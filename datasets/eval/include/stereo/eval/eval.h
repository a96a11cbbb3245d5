// The evaluation engine behind `stereo eval`: runs pipelines on benchmark scenes, scores them
// with the metrics that fit each dataset, and renders / saves / merges the results.
//
//   EvalOptions options;
//   options.data_roots = {"/data/middlebury2014"};
//   options.pipelines = {ResolvePipelineSpec("sgm")};
//   EvalRun run = RunEvaluation(options, nullptr);
//   std::cout << RenderTables(run, TableFormat::kMarkdown);
//
// Metrics per dataset (stereo::metrics semantics in parentheses; all in percent except errors):
//   Middlebury 2001-2014 (kMiddlebury, estimates clipped to the search range):
//       bad2.0_noc, bad2.0_all (error > 2 px or no estimate), avgerr, rms (over valid estimates,
//       all pixels), invalid (% of GT pixels without estimate). Middlebury 2014: errors and
//       thresholds in full-resolution pixels like the MiddEval3 website (SceneRef::
//       full_resolution_scale: H x2, Q x4), estimates rounded when calib.txt says isint=1.
//   KITTI 2012 (kKitti, devkit background interpolation; the devkit's names): Out2..Out5_noc /
//       _all (error > 2..5 px, no 5% rule), Avg_noc, Avg_all (mean error), density (% of GT
//       pixels with an original estimate), D1_all (the 2015 rule, for comparison)
//   KITTI 2015 (kKitti): D1_all, D1_noc, D1_bg, D1_fg (background / foreground by obj_map),
//       EPE (all), density
//   _noc figures of both KITTIs are scored against disp_noc's own values, as the devkits do.
//   ETH3D (kMiddlebury, no clipping): bad1.0_noc, bad1.0_all, EPE (all, valid estimates)
//   SceneFlow (kPlain: valid estimates only): EPE, bad1, bad3 (all pixels), invalid
// `_noc` figures appear only when the scene has a non-occlusion mask. Scenes without ground truth
// (test splits) are run, timed and saved with --out, but have no metrics ("-" in the tables). Each table row also has
// time_s: the pipeline's wall time on the scene. Summaries are the mean of the per-scene figures
// over the scenes where a figure is defined (the benchmarks' table average).
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "stereo/core/disparity_map.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/dataset.h"

namespace stereo::eval {

// One pipeline on one scene.
struct SceneResult {
  std::string pipeline;   // pipeline label (PipelineSpec::name)
  std::string dataset;    // "middlebury2014", "kitti2015", ...
  std::string scene;      // SceneRef::name, e.g. "middlebury2014/trainingQ/Motorcycle"
  int width = 0, height = 0;
  int min_disparity = 0, max_disparity = 0;  // the range searched
  double seconds = 0.0;                     // pipeline wall time
  std::vector<std::pair<std::string, double>> metrics;  // in table order; NaN = undefined
};

// Everything a run (or a merge of shard runs) produced.
struct EvalRun {
  std::vector<std::string> pipelines;  // labels, in -p order
  std::vector<std::string> specs;      // canonical spec text per pipeline
  std::vector<SceneResult> results;
  std::string weights_hash;            // RunWeightsHash(options); "" = no weights
};

struct EvalOptions {
  std::vector<std::string> data_roots;    // scene, dataset or tree folders (DiscoverScenes)
  std::vector<PipelineSpec> pipelines;    // run in this order; labels must be distinct
  std::optional<int> min_disparity, max_disparity;  // override every scene's range when set
  int shard_index = 0, shard_count = 1;   // evaluate scenes with index % count == index
  std::string out_dir;                    // submission-format disparities; empty = none
  int num_threads = -1;
  size_t max_memory_bytes = 0;
  // The --weights file (already applied to the specs' learned stages by ApplyWeightsOption); it
  // and every weights=FILE of the specs are hashed into EvalRun::weights_hash.
  std::string weights_path;
  bool fuse = true;  // Context::fuse: fused kernels for adjacent stages (--no-fuse: false)
  // Results of an earlier run (resume). A result is reused only when it was made with the same
  // canonical spec (EvalRun::specs of its pipeline label), the same weights content
  // (EvalRun::weights_hash) and the range this run would search on that scene; every other one
  // is run again (see CheckPrevious).
  EvalRun previous;
  bool IsValid(std::string* error) const;
};

// "fnv1a64:<16 hex digits>" of the file's bytes; "" for an empty path. Throws IoError.
std::string WeightsHash(const std::string& path);
// The weights key of a run: WeightsHash of the --weights file and of every weights=FILE option in
// the specs, in path order, joined by ','; "" when no pipeline uses weights.
std::string RunWeightsHash(const EvalOptions& options);

// Splits options.previous into the results RunEvaluation will reuse and the count of stale ones
// (made with another spec text, other weights or another range, or for a pipeline label not in
// options.pipelines), discovering the scenes of options.data_roots to know each one's range.
struct PreviousResults {
  EvalRun usable;
  size_t stale = 0;
};
PreviousResults CheckPrevious(const EvalOptions& options);

// Progress after each (scene, pipeline): done / total and the finished result.
using ProgressFn = std::function<void(size_t done, size_t total, const SceneResult& result)>;

// Discovers the scenes (sorted, duplicates across roots removed), keeps this shard's, and runs
// every pipeline on each. Throws InvalidArgument for bad options or a root without scenes and
// rethrows any stage error prefixed with the scene and pipeline. `on_result` (may be empty) is
// called after each new result, e.g. to save partial results.
EvalRun RunEvaluation(const EvalOptions& options, const ProgressFn& on_result);


// The table metrics of one estimate on one scene (columns as listed at the top). Throws
// InvalidArgument when the scene has no ground truth.
std::vector<std::pair<std::string, double>> ScoreScene(const datasets::Scene& scene,
                                                       const DisparityMap& estimate);

// Writes `estimate` in the scene's benchmark submission layout under out_dir/<SafeLabel(pipeline)>:
//   Middlebury: <scene minus dataset prefix>/disp0<LABEL>.pfm + time<LABEL>.txt (seconds)
//   KITTI 2015: disp_0/<frame>.png (16-bit; negative or >= 256 px disparities written as invalid)
//   KITTI 2012: kitti2012/disp_0/<frame>.png (same; a separate folder so frame ids cannot clash)
//   ETH3D:      low_res_two_view/<scene>.pfm + <scene>.txt ("runtime <seconds>")
//   SceneFlow:  sceneflow/<scene minus dataset prefix>.pfm
// Returns the disparity file written.
std::string WriteSubmission(const std::string& out_dir, const std::string& pipeline,
                            const datasets::SceneRef& scene, const DisparityMap& estimate,
                            double seconds);

enum class TableFormat { kMarkdown, kCsv, kJson };
// Per-scene table and per-dataset summary. Markdown: for each dataset one table of scenes and one
// summary table; CSV: one long table "table,dataset,pipeline,scene,metric,value"; JSON: the
// results document (ResultsToJson) plus a "summary" array.
std::string RenderTables(const EvalRun& run, TableFormat format);

// Mean over scenes per (dataset, pipeline); rows in dataset, then pipeline order.
struct SummaryRow {
  std::string dataset, pipeline;
  size_t num_scenes = 0;
  std::vector<std::pair<std::string, double>> metrics;  // includes "time_s"
};
std::vector<SummaryRow> Summarize(const EvalRun& run);

// The results document of --results / --merge:
//   {"format": "stereo-eval-results", "version": 1, "pipelines": [...], "specs": [...],
//    "results": [{"pipeline", "dataset", "scene", "width", "height", "min_disp", "max_disp",
//                 "seconds", "metrics": {"name": value, ...}}, ...]}
// NaN and INF are written as the strings "nan", "inf", "-inf" (OpenCV's JSON reader has no null).
std::string ResultsToJson(const EvalRun& run);
// Throws IoError / FormatError naming the file.
EvalRun ReadResultsFile(const std::string& path);
// Union of several runs: pipelines in first-seen order, results sorted (dataset, pipeline order,
// scene). A (pipeline, scene) pair present twice must agree or FormatError is thrown.
EvalRun MergeRuns(const std::vector<EvalRun>& runs);
// Sorts results into table order (dataset, pipeline order, scene).
void SortResults(EvalRun* run);

// A label usable as a folder name: [A-Za-z0-9._-], others replaced by '_', at most 64 chars.
std::string SafeLabel(const std::string& label);

}  // namespace stereo::eval
